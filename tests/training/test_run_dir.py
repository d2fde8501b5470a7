"""Run directories never lose or mix data (`boots_trl/training/run_dir.py`): one run
per directory, resume checks, one writer, unusable directories refused in one line."""

from __future__ import annotations

import json
import os

import pytest

from boots_trl.config import ConfigError
from boots_trl.training.config import SacBootsConfig, expand_run_dir, run_name
from boots_trl.training.run_dir import RunLock, holds_a_run, tensorboard_dir
from tests.conftest import load_recipe
from tests.training.helpers import SMOKE, _copy, _snapshot, _train


def test_the_default_run_dir_is_named_by_env_recipe_and_seed(tmp_path):
    """``outputs/<Env>__<recipe>__s<seed>`` (CleanRL's / SB3's run names): two envs or seeds
    never share a directory; a given run_dir wins; another placeholder is one line."""
    cfg = SacBootsConfig(env="Hopper", seed=3)
    assert run_name(cfg, "mbsac_boots") == "Hopper__mbsac_boots__s3"
    assert expand_run_dir(cfg, "mbsac_boots") == "outputs/Hopper__mbsac_boots__s3"
    given = SacBootsConfig(env="Hopper-v5", seed=3, run_dir="runs/{env}_{seed}")
    assert expand_run_dir(given, "sac_boots") == "runs/Hopper_3"
    plain = SacBootsConfig(run_dir="outputs/hc")
    assert expand_run_dir(plain, "sac_boots") == "outputs/hc"
    for bad, message in (("out/{envv}", r"unknown placeholders \['envv'\]"),
                         ("out/{seed", "not a valid template")):  # fmt: skip
        with pytest.raises(ConfigError, match=message):
            expand_run_dir(SacBootsConfig(run_dir=bad), "sac_boots")
    recipe = load_recipe("sac_boots")  # no run_dir given: the default
    summary = recipe.main(recipe.resolve_config([*SMOKE, "seed=2", "total_frames=150"]))
    assert summary["run_dir"] == "outputs/HalfCheetah__sac_boots__s2"
    run_dir = tmp_path / summary["run_dir"]  # the tests run in tmp_path
    assert (run_dir / "config.json").is_file() and holds_a_run(run_dir)
    stored = json.loads((run_dir / "config.json").read_text())["config"]
    assert stored["run_dir"] == summary["run_dir"]  # what it became, not the template


def test_tensorboard_events_live_in_the_run_dir_or_in_an_older_runs_tb(tmp_path):
    run_dir = tmp_path / "run"
    assert tensorboard_dir(run_dir) == run_dir and not holds_a_run(run_dir)
    (run_dir / "tb").mkdir(parents=True)
    assert tensorboard_dir(run_dir) == run_dir  # an empty tb/ is no older run's events
    (run_dir / "tb" / "events.out.tfevents.1.host").write_bytes(b"")
    assert tensorboard_dir(run_dir) == run_dir / "tb" and holds_a_run(run_dir)
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    (fresh / "events.out.tfevents.1.host").write_bytes(b"")
    assert holds_a_run(fresh)  # events alone mark a used directory


def test_a_fresh_run_refuses_a_used_directory_and_changes_nothing(finished_run, tmp_path):
    run_dir = _copy(finished_run, tmp_path)
    before = _snapshot(run_dir)
    with pytest.raises(ConfigError, match="already holds a run: continue it with resume=true"):
        _train(run_dir)
    assert _snapshot(run_dir) == before
    summary = _train(run_dir, "if_run_dir_exists=new")
    assert summary["run_dir"] == str(tmp_path / "run_1") and not summary["resumed"]
    assert json.loads((tmp_path / "run_1" / "config.json").read_text())["config"]["run_dir"] == (
        str(tmp_path / "run_1")
    )
    assert _snapshot(run_dir) == before


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["env=walker2d"], r"env: 'HalfCheetah' -> 'Walker2d'"),  # same shapes as HalfCheetah
        (["env=ant"], r"env: 'HalfCheetah' -> 'Ant'"),  # other shapes
        (["sac.actor_cells=[64,64]"], r"sac.actor_cells: \[32, 32\] -> \[64, 64\]"),
        (["buffer_size=500"], r"buffer_size: 10000 -> 500"),
    ],
)
def test_resume_refuses_settings_that_change_what_the_run_means(
    finished_run, tmp_path, overrides, message
):
    run_dir = _copy(finished_run, tmp_path)
    before = _snapshot(run_dir)
    with pytest.raises(ConfigError, match=message):
        _train(run_dir, "resume=true", "total_frames=300", *overrides)
    assert _snapshot(run_dir) == before
    # safe settings may change
    summary = _train(run_dir, "resume=true", "total_frames=300", "eval.interval=1000", "threads=2")
    assert summary["start_frames"] == 200 and summary["frames"] == 300


def test_a_second_writer_is_refused_while_the_lock_is_held(finished_run, tmp_path):
    run_dir = _copy(finished_run, tmp_path)
    lock = RunLock(run_dir)
    try:
        with pytest.raises(ConfigError, match=f"in use by pid {os.getpid()} on"):
            _train(run_dir, "resume=true", "total_frames=300")
    finally:
        lock.release()
    assert _train(run_dir, "resume=true", "total_frames=300")["frames"] == 300


def test_unusable_run_dirs_are_refused_in_one_line_and_nothing_is_created(finished_run, tmp_path):
    """A file as run_dir, one that cannot be made, resume of a missing directory, a corrupt
    config.json: each a ``ConfigError`` naming the problem; no directory or lock appears."""
    a_file = tmp_path / "a_file"
    a_file.write_text("not a run")
    with pytest.raises(ConfigError, match="is a file, not a directory"):
        _train(a_file)
    missing = tmp_path / "missing"
    with pytest.raises(ConfigError, match="holds no run to resume"):
        _train(missing, "resume=true")
    assert not missing.exists()
    run_dir = _copy(finished_run, tmp_path)
    (run_dir / "config.json").write_text('{"recipe": "sac_boots", "config": {"env": ')
    with pytest.raises(ConfigError, match=r"config.json cannot be read as a run's config"):
        _train(run_dir, "resume=true", "total_frames=300")
    # a directory that cannot be made (read-only place; here: below a file, which root can't
    # bypass either)
    with pytest.raises(ConfigError, match=r"a_file/run: .*a_file is a file, not a directory"):
        _train(a_file / "run")


def test_a_config_json_from_before_agent_ignored_groups_still_resumes(finished_run, tmp_path):
    run_dir = _copy(finished_run, tmp_path)
    path = run_dir / "config.json"
    payload = json.loads(path.read_text())
    del payload["config"]["agent_ignored_groups"]
    path.write_text(json.dumps(payload))
    assert _train(run_dir, "resume=true", "total_frames=300")["frames"] == 300
    with pytest.raises(ConfigError, match=r"agent_ignored_groups: \[\] -> \['qvel'\]"):
        _train(run_dir, "resume=true", "total_frames=400", "agent_ignored_groups=[qvel]")
