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
