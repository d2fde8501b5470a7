"""Typed config overrides: coercion, nesting and clear errors."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from boots_trl.config import apply_overrides, config_to_hparams


@dataclass(frozen=True)
class Inner:
    lr: float = 1e-3
    width: int | None = None


@dataclass(frozen=True)
class Outer:
    seed: int = 0
    name: str = "run"
    verbose: bool = False
    horizons: tuple[int, ...] = (10,)
    inner: Inner = field(default_factory=Inner)


def test_overrides_coerce_types_and_nest():
    cfg = apply_overrides(
        Outer(), ["seed=3", "verbose=true", "horizons=4,8", "inner.lr=0.5", "inner.width=64"]
    )
    assert cfg == Outer(3, "run", True, (4, 8), Inner(0.5, 64))
    assert apply_overrides(cfg, ["inner.width=none"]).inner.width is None
    assert Outer().seed == 0  # the defaults are untouched
    assert config_to_hparams(cfg) == {
        "seed": 3, "name": "run", "verbose": True, "horizons": "(4, 8)",
        "inner.lr": 0.5, "inner.width": 64,
    }  # fmt: skip


@pytest.mark.parametrize(
    ("override", "error", "message"),
    [
        ("sed=1", KeyError, r"valid keys here: \['seed', 'name'"),
        ("inner.depth=2", KeyError, r"valid keys here: \['lr', 'width'\]"),
        ("inner=3", KeyError, "is a section"),
        ("seed=abc", ValueError, "seed expects int"),
        ("verbose=maybe", ValueError, "expects a bool"),
        ("seed", ValueError, "key=value"),
    ],
)
def test_bad_overrides_raise_named_errors(override, error, message):
    with pytest.raises(error, match=message):
        apply_overrides(Outer(), [override])


def test_config_round_trips_through_json_and_rejects_unknown_keys():
    import json

    from boots_trl.config import config_from_dict, config_to_dict

    cfg = apply_overrides(Outer(), ["seed=3", "horizons=4,8", "inner.width=64"])
    back = config_from_dict(Outer, json.loads(json.dumps(config_to_dict(cfg))))
    assert back == cfg and isinstance(back.horizons, tuple)
    assert config_from_dict(Outer, {"seed": 5}) == Outer(seed=5)  # missing keys keep defaults
    with pytest.raises(KeyError, match="unknown config keys"):
        config_from_dict(Outer, {"sede": 5})


def test_sac_run_loads_back_from_its_directory(tmp_path):
    from conftest import load_recipe

    recipe = load_recipe("sac_boots")
    run_dir = tmp_path / "run"
    cfg = recipe.resolve_config(["preset=smoke", f"run_dir={run_dir}", "eval.boots=false"])
    recipe.main(cfg)
    run = recipe.load_run(run_dir, {"sac_boots": (recipe.CONFIG_CLASS, recipe.build_run)})
    assert run.resumed and run.state["frames"] == 200 and len(run.buffer) == 200
    import dataclasses

    assert run.cfg == dataclasses.replace(cfg, resume=True)
    with pytest.raises(FileNotFoundError, match="config.json"):
        recipe.load_run(tmp_path, {})
