"""Configs (`boots_trl/config.py`): Hydra composition over dataclass schemas, clear
one-line errors, the CLI (through `recipes/sac_boots.py`)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from boots_trl.config import ConfigError, compose_config, config_from_dict, config_to_dict

REPO = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Inner:
    lr: float = 1e-3
    width: int | None = None


@dataclass(frozen=True)
class Outer:
    preset: str = "small"
    seed: int = 0
    name: str = "run"
    verbose: bool = False
    horizons: tuple[int, ...] = (10,)
    inner: Inner = field(default_factory=Inner)


@pytest.fixture
def config_dir(tmp_path) -> Path:
    """A recipe-shaped config dir: primary YAML over the schema, a ``preset`` group."""
    root = tmp_path / "configs" / "demo"
    (root / "preset").mkdir(parents=True)
    (root / "demo.yaml").write_text("defaults:\n  - demo_schema\n  - preset: small\n  - _self_\n")
    (root / "preset" / "small.yaml").write_text("# @package _global_\npreset: small\n")
    (root / "preset" / "big.yaml").write_text(
        "# @package _global_\npreset: big\nhorizons: [4, 8]\ninner:\n  width: 512\n"
    )
    return root


def test_compose_applies_the_group_then_overrides(config_dir):
    cfg = compose_config(Outer, "demo", config_dir, ["preset=big", "seed=3", "inner.lr=0.5"])
    assert cfg == Outer("big", 3, "run", False, (4, 8), Inner(0.5, 512))
    assert isinstance(cfg.horizons, tuple)
    assert compose_config(Outer, "demo", config_dir) == Outer()  # the dataclass defaults
    # the pre-Hydra spellings of sequences still work outside multirun
    assert compose_config(Outer, "demo", config_dir, ["horizons=1,2"]).horizons == (1, 2)
    assert compose_config(Outer, "demo", config_dir, ["horizons="]).horizons == ()
    assert compose_config(Outer, "demo", config_dir, ["inner.width=null"]).inner.width is None


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["sed=1"], r"unknown config key 'sed'; valid keys in the top level: \['preset', 'seed'"),
        (["inner.depth=2"], r"valid keys in inner: \['lr', 'width'\]"),
        (["seed.x=2"], r"'seed' has no sub-keys"),
        (["seed=abc"], r"^seed: Value 'abc' of type 'str' could not be converted to Integer"),
        (["verbose=maybe"], r"^verbose: "),
        (["inner=3"], r"^inner: "),
        (["preset=huge"], r"preset must be one of \['big', 'small'\], got 'huge'"),
        (["seed=1", "seed=2"], r"'seed' given twice \('seed=1' and 'seed=2'\)"),
        (["seed=1,2"], r"is a sweep; run with -m"),
        (["seed"], r"cannot parse the overrides"),
    ],
)
def test_bad_overrides_raise_one_line_errors(config_dir, overrides, message):
    with pytest.raises(ConfigError, match=message) as error:
        compose_config(Outer, "demo", config_dir, overrides)
    assert "\n" not in str(error.value)


def test_config_round_trips_through_json_and_rejects_unknown_keys(config_dir):
    cfg = compose_config(Outer, "demo", config_dir, ["seed=3", "horizons=[4,8]", "inner.width=64"])
    back = config_from_dict(Outer, json.loads(json.dumps(config_to_dict(cfg))))
    assert back == cfg and isinstance(back.horizons, tuple)
    assert config_from_dict(Outer, {"seed": 5}) == Outer(seed=5)  # missing keys keep defaults
    with pytest.raises(KeyError, match="unknown config keys"):
        config_from_dict(Outer, {"sede": 5})


def _cli(*argv: str, cwd: Path, timeout: float = 240) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    command = [sys.executable, str(REPO / "recipes" / "sac_boots.py"), *argv]
    return subprocess.run(
        command, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["no_such_key=1"], "unknown config key 'no_such_key'"),
        (
            ["preset=smoke", "eval.planner.cem.num_elites=100"],
            "eval.planner.cem.num_elites must be in [1, num_candidates",
        ),
        (
            ["eval.planner.cem.keep_elites=60"],
            "eval.planner.cem.keep_elites must be None or in [0, min(num_elites, num_candidates",
        ),
        (["eval.num_elites=20"], "'eval.num_elites' has moved: give eval.planner.cem.num_elites="),
        (["env=cartpole"], "env must be one of ['ant', 'halfcheetah'"),
        (["threads=0"], "threads must be >= 1, got 0"),
        (["threads=100000"], "threads must be an int in [1, "),
    ],
)
def test_cli_mistakes_are_one_line_without_traceback(tmp_path, argv, message):
    result = _cli(*argv, f"run_dir={tmp_path / 'run'}", cwd=tmp_path, timeout=120)
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().splitlines() == [f"error: {result.stderr.strip()[7:]}"]
    assert message in result.stderr and "Traceback" not in result.stderr + result.stdout
    assert not (tmp_path / "run").exists()  # refused before anything was built


def test_cli_help_and_resolved_config(tmp_path):
    help_text = _cli("--help", cwd=tmp_path, timeout=120).stdout
    assert "env: ant, halfcheetah, hopper, humanoid, walker2d" in help_text
    assert "preset: cleanrl, default, smoke" in help_text
    assert "num_candidates: 128" in help_text  # the keys with their defaults
    resolved = _cli(
        "env=hopper", "eval.planner.horizon=8", "--cfg", "job", cwd=tmp_path, timeout=120
    )
    assert resolved.returncode == 0, resolved.stderr
    assert "env: Hopper" in resolved.stdout and "horizon: 8" in resolved.stdout


def test_multirun_runs_each_job_in_its_own_process_and_directory(tmp_path):
    base = tmp_path / "sweep"
    args = ["-m", "seed=0,1", "preset=smoke", "eval.boots=false", f"run_dir={base}"]
    result = _cli(*args, cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    for seed in (0, 1):
        stored = json.loads((base / f"seed={seed}" / "config.json").read_text())
        assert stored["config"]["seed"] == seed
        assert stored["config"]["run_dir"] == str(base / f"seed={seed}")
        assert (base / f"seed={seed}" / "checkpoints").is_dir()
    assert not list(tmp_path.glob("multirun*")) and not (tmp_path / ".hydra").exists()


def test_a_multirun_over_seeds_uses_each_seeds_default_run_dir(tmp_path):
    """``-m seed=0,1`` without run_dir: ``outputs/HalfCheetah__sac_boots__s<seed>`` each, no
    folder named after the template's ``{placeholders}``."""
    args = ["-m", "seed=0,1", "preset=smoke", "eval.boots=false", "total_frames=150"]
    result = _cli(*args, cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    made = sorted(p.name for p in (tmp_path / "outputs").iterdir() if p.is_dir())
    assert made == ["HalfCheetah__sac_boots__s0", "HalfCheetah__sac_boots__s1"]
    for seed in (0, 1):
        stored = json.loads((tmp_path / "outputs" / made[seed] / "config.json").read_text())
        assert stored["config"]["seed"] == seed
    assert not [p for p in tmp_path.rglob("*") if "{" in p.name]
    assert not list(tmp_path.glob("multirun*"))  # Hydra's record: below outputs/, if anywhere
