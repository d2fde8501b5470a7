"""Run directories never lose or mix data (`boots_trl/training/run_dir.py`): one run
per directory, resume checks, one writer, unusable directories refused in one line."""

from __future__ import annotations

import json
import os

import pytest

from boots_trl.config import ConfigError
from boots_trl.training.run_dir import RunLock
from tests.training.helpers import _copy, _snapshot, _train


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
