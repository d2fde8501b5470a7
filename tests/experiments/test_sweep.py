"""The sweep (`boots_trl/experiments/sweep.py`): its configuration, checked without
Ray (the prepared paper-scale MBPO sweep composes into the authors' per-env settings, bad
overrides fail before anything starts), and a two-trial smoke sweep on a local Ray
instance, one worker killed mid-trial and the trial finishing from its checkpoint."""

from __future__ import annotations

import json
import os
import sys
import threading
import time
from pathlib import Path

import pytest

from boots_trl.config import ConfigError
from boots_trl.experiments import sweep
from tests.conftest import load_recipe

try:
    import ray
except ImportError:  # the optional extra: only the Ray smoke sweep needs it
    ray = None


KILLED = "killed-once"


def _kill_after_first_checkpoint(spec: dict) -> None:
    """Watch the run dir; at its first checkpoint end this worker process abruptly."""
    marker = Path(spec["dir"]).parent.parent / f"{KILLED}-{spec['name']}"
    checkpoints = Path(spec["dir"]) / "checkpoints"

    def watch() -> None:
        while not any(checkpoints.glob("checkpoint-*")):
            time.sleep(0.02)
        time.sleep(0.2)  # let the save finish (checksums are written last)
        marker.write_text(str(os.getpid()))
        os._exit(1)  # the worker dies: no cleanup, no signal handler, no checkpoint

    threading.Thread(target=watch, daemon=True).start()


def killing_trainable(config: dict) -> None:
    """The sweep's trainable, but the seed-1 training trial's first worker dies mid-run."""
    spec = config["spec"]
    marker = Path(spec["dir"]).parent.parent / f"{KILLED}-{spec['name']}"
    if spec["kind"] == "train" and spec["name"].endswith("seed1") and not marker.exists():
        _kill_after_first_checkpoint(spec)
    sweep._tune_trainable(config)


@pytest.fixture
def local_ray():
    """A local Ray instance whose workers can import this test module (for its trainable)."""
    root = str(Path(__file__).resolve().parents[2])  # where the package `tests` imports from
    path = os.pathsep.join([root, *sys.path])
    ray.init(num_cpus=2, include_dashboard=False, runtime_env={"env_vars": {"PYTHONPATH": path}})
    yield
    ray.shutdown()


@pytest.mark.skipif(
    ray is None, reason='the sweep needs the optional extra: pip install -e ".[ray]"'
)
def test_sweep_on_local_ray_survives_a_killed_worker_and_skips_finished_trials(tmp_path, local_ray):
    recipe = load_recipe("sweep")
    cfg = recipe.resolve_config(
        [
            "seeds=[0,1]",
            'train_overrides=["preset=smoke","eval.boots=false","total_frames=300"]',
            'ablation_overrides=["horizons=[1]","dynamics=[model,oracle]","max_steps=10"]',
            f"sweep_dir={tmp_path}",
            "num_cpus=2",
        ]
    )
    result = recipe.main(cfg, trainable=killing_trainable)
    runs = {r["name"]: r for r in result["training"]}
    assert set(runs) == {"halfcheetah-seed0", "halfcheetah-seed1"}
    killed_pid = int((tmp_path / f"{KILLED}-halfcheetah-seed1").read_text())
    retried = runs["halfcheetah-seed1"]
    assert retried["pid"] != killed_pid  # a new worker finished it ...
    assert retried["resumed"] and retried["start_frames"] >= 100  # ... from the checkpoint
    assert retried["frames"] == 300  # and the step count continued to the end
    assert (
        runs["halfcheetah-seed0"]["start_frames"] == 0 and not runs["halfcheetah-seed0"]["resumed"]
    )
    # the merged table: policy and BOOTS k = 1 with model and oracle, over both seeds
    table = {(r["variant"], r["k"]): r for r in result["table"]}
    assert set(table) == {("policy", 0), ("model", 1), ("oracle", 1)}
    assert all(r["runs"] == 2 and r["env"] == "halfcheetah" for r in result["table"])
    assert (tmp_path / "table.md").read_text().startswith("| env | variant | k |")
    assert (tmp_path / "sweep.png").stat().st_size > 5_000
    payload = json.loads((tmp_path / "results.json").read_text())
    assert payload["table"] == result["table"]
    assert any((tmp_path / "tb" / "summary").glob("events.out.tfevents.*"))
    for name in runs:  # one TensorBoard run per trial, under the sweep dir
        assert any((tmp_path / "runs" / name).glob("events.out.tfevents.*"))
    # a restarted sweep (its driver died, say) skips every finished trial, starts no trial
    ray.shutdown()
    again = recipe.main(cfg)
    assert not ray.is_initialized()
    assert sorted(again["skipped"]) == sorted([*runs, *runs])  # train + ablation trials
    assert again["table"] == result["table"]


def test_sweep_config_errors():
    recipe = load_recipe("sweep")
    with pytest.raises(ValueError, match="recipe must be one of"):
        recipe.resolve_config(["recipe=dqn"])
    with pytest.raises(ValueError, match="may not set env, seed, run_dir or resume"):
        recipe.resolve_config(['train_overrides=["seed=3"]'])
    with pytest.raises(ValueError, match="may not set runs, out_dir or merge"):
        recipe.resolve_config(['ablation_overrides=["out_dir=/tmp/x"]'])
    with pytest.raises(ValueError, match="must not repeat"):
        recipe.resolve_config(["seeds=[0,0]"])


def test_mbpo_paper_sweep_dry_run_checks_every_trial(tmp_path):
    """``preset=mbpo_paper dry_run=true``: ten trials with MBPO's G and budgets, nothing run,
    checked on a CPU machine too (the preset names cuda: a dry run does not ask for it)."""
    recipe = load_recipe("sweep")
    cfg = recipe.resolve_config(["preset=mbpo_paper", "dry_run=true", f"sweep_dir={tmp_path}/s"])
    result = recipe.main(cfg)
    configs = {(c.env, c.seed): c for c in result["trial_configs"]}
    envs = ("HalfCheetah", "Hopper", "Walker2d", "Ant", "Humanoid")
    assert sorted(configs) == sorted((env, seed) for env in envs for seed in (0, 1))
    updates = {env: configs[env, 0].mbpo.updates_per_step for env in envs}
    assert updates == {"HalfCheetah": 40, "Hopper": 20, "Walker2d": 20, "Ant": 20, "Humanoid": 20}
    frames = {env: configs[env, 1].total_frames for env in envs}
    assert frames == {**dict.fromkeys(envs, 300_000), "Hopper": 125_000}
    for c in configs.values():
        assert c.device == "cuda" and c.eval.boots and c.model.kind == "ensemble"
        assert c.mbpo.rollout_batch_size == 100_000
    assert configs["Humanoid", 0].model.ensemble_hidden == 400
    assert not (tmp_path / "s").exists()  # a dry run writes nothing


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (['env_overrides=["walker2d:total_frames=5"]'], "env_overrides items"),
        (["env_overrides=[halfcheetah]"], "env_overrides items"),
        (['env_overrides=["halfcheetah:seed=3"]'], "may not set env, seed"),
        (['train_overrides=["sac.lrr=1"]'], "trial halfcheetah-seed0"),
        (['train_overrides=["total_frames=0"]'], "trial halfcheetah-seed0: total_frames"),
        (['ablation_overrides=["horizon=[4]"]'], "ablation_overrides"),
    ],
)
def test_bad_sweep_settings_fail_before_ray_naming_the_problem(tmp_path, overrides, message):
    recipe = load_recipe("sweep")
    with pytest.raises(ConfigError, match=message):
        cfg = recipe.resolve_config([*overrides, "dry_run=true", f"sweep_dir={tmp_path}"])
        recipe.main(cfg)


def test_env_overrides_replace_the_shared_value_for_that_env_only(tmp_path):
    recipe = load_recipe("sweep")
    cfg = recipe.resolve_config(
        [
            "envs=[halfcheetah,hopper]",
            "seeds=[0]",
            'train_overrides=["total_frames=3000","preset=smoke"]',
            'env_overrides=["hopper:total_frames=2000"]',
            "dry_run=true",
            f"sweep_dir={tmp_path}",
        ]
    )
    frames = {c.env: c.total_frames for c in recipe.main(cfg)["trial_configs"]}
    assert frames == {"HalfCheetah": 3000, "Hopper": 2000}
