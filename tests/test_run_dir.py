"""Run directories never lose or mix data: one run per directory, verified checkpoints,
resume checks, one writer, interrupts, data-sized checkpoints, no duplicate TensorBoard steps."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from boots_trl.config import ConfigError
from boots_trl.training.checkpoints import CHECKSUMS, list_checkpoints
from boots_trl.training.run_dir import RunLock
from tests.conftest import load_recipe

REPO = Path(__file__).resolve().parents[1]
SMOKE = ["preset=smoke", "eval.boots=false"]


def _train(run_dir: Path, *overrides: str) -> dict:
    recipe = load_recipe("sac_boots")
    return recipe.main(recipe.resolve_config([*SMOKE, f"run_dir={run_dir}", *overrides]))


def _snapshot(root: Path) -> dict[str, str]:
    """Every file under ``root`` (the lock file aside) with its SHA-256."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.name != ".lock"
    }


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    """A finished 200-step smoke run (checkpoints at 100 and 200), copied by each test."""
    run_dir = tmp_path_factory.mktemp("base") / "run"
    cwd = os.getcwd()
    os.chdir(run_dir.parent)
    try:
        _train(run_dir)
    finally:
        os.chdir(cwd)
    return run_dir


def _copy(run: Path, tmp_path: Path) -> Path:
    target = tmp_path / "run"
    shutil.copytree(run, target)
    return target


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


def _damage_truncate(checkpoint: Path) -> None:
    tensor = max((checkpoint / "components").rglob("*.memmap"), key=lambda p: p.stat().st_size)
    tensor.write_bytes(tensor.read_bytes()[: tensor.stat().st_size // 8])


def _damage_remove(checkpoint: Path) -> None:
    next((checkpoint / "components").rglob("*.memmap")).unlink()


def _damage_run_state(checkpoint: Path) -> None:
    state = next(p for p in (checkpoint / "components").iterdir() if "run_state" in p.name)
    next(p for p in state.rglob("*") if p.is_file()).write_text("{not json")


@pytest.mark.parametrize("damage", [_damage_truncate, _damage_remove, _damage_run_state])
def test_resume_skips_a_damaged_checkpoint_for_the_newest_intact_one(
    finished_run, tmp_path, capsys, damage
):
    run_dir = _copy(finished_run, tmp_path)
    newest, older = list_checkpoints(run_dir / "checkpoints")
    damage(newest)
    damaged = _snapshot(newest)
    summary = _train(run_dir, "resume=true", "total_frames=300")
    assert summary["resumed"] and summary["start_frames"] == 100 and summary["frames"] == 300
    assert summary["replay_size"] == 300  # 100 restored from the intact checkpoint + 200 new
    out = capsys.readouterr()
    assert f"checkpoint damaged, not loaded: {newest.name}" in out.err  # with the errors
    assert "[resume] from the checkpoint at 100 env steps" in out.err
    assert older.name == "checkpoint-000000000100"
    # the damaged checkpoint is kept aside, untouched: nothing loaded from or written into it
    kept = newest.with_name(f"{newest.name}.damaged")
    assert _snapshot(kept) == damaged and f"kept as {kept.name}" in out.err
    assert [p.name for p in list_checkpoints(run_dir / "checkpoints")] == [
        "checkpoint-000000000300",
        "checkpoint-000000000200",
    ]


def test_resume_refuses_when_no_checkpoint_is_intact(finished_run, tmp_path):
    run_dir = _copy(finished_run, tmp_path)
    for checkpoint in list_checkpoints(run_dir / "checkpoints"):
        _damage_truncate(checkpoint)
    with pytest.raises(ConfigError, match="holds no intact checkpoint"):
        _train(run_dir, "resume=true", "total_frames=300")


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


def test_stale_staging_folders_of_a_killed_save_are_removed(finished_run, tmp_path, capsys):
    run_dir = _copy(finished_run, tmp_path)
    checkpoints = run_dir / "checkpoints"
    for name in (".checkpoint-000000000300.stage-0123abcd", ".delete-4567"):
        (checkpoints / name).mkdir()
        (checkpoints / name / "tensor.memmap").write_bytes(b"\0" * 1000)
    _train(run_dir, "resume=true", "total_frames=300")
    assert not list(checkpoints.glob(".checkpoint-*")) and not list(checkpoints.glob(".delete-*"))
    assert "removed 2 stale staging folder(s)" in capsys.readouterr().err  # notes: stderr


def test_checkpoints_scale_with_the_data_not_the_buffer_capacity(tmp_path):
    summary = _train(tmp_path / "run", "buffer_size=1000000")
    assert summary["replay_size"] == 200
    newest = list_checkpoints(tmp_path / "run" / "checkpoints")[0]
    size = sum(p.stat().st_size for p in newest.rglob("*") if p.is_file())
    assert size < 5 * 2**20, size  # was 201 MB: the buffer's full capacity
    assert (newest / CHECKSUMS).is_file()
    stored = json.loads((tmp_path / "run" / "config.json").read_text())["config"]
    config_file = next((newest / "components").glob("*-config/*.json"))
    assert json.loads(config_file.read_text()) == stored  # the config travels with each checkpoint
    from boots_trl.training import load_run

    run = load_run(tmp_path / "run")  # the filled replay comes back, same storage order
    assert len(run.buffer) == 200 and run.buffer._writer._cursor == 200


def _scalar_steps(run_dir: Path) -> dict[str, list[int]]:
    events = EventAccumulator(str(run_dir / "tb"))
    events.Reload()
    return {tag: [e.step for e in events.Scalars(tag)] for tag in events.Tags()["scalars"]}


def test_a_resumed_run_logs_no_step_twice(tmp_path):
    run_dir = tmp_path / "run"
    _train(run_dir, "total_frames=300", "eval.interval=250")  # eval at 250, checkpoints 200, 300
    shutil.rmtree(list_checkpoints(run_dir / "checkpoints")[0])  # as if killed before 300's save
    summary = _train(run_dir, "resume=true", "total_frames=300", "eval.interval=250")
    assert summary["start_frames"] == 200
    steps = _scalar_steps(run_dir)
    assert steps["eval/policy_return"] == [250]
    for tag, values in steps.items():
        assert len(values) == len(set(values)), tag


def _start(run_dir: Path, *overrides: str, checkpoint_interval: int = 100000) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
    command = [sys.executable, str(REPO / "recipes" / "sac_boots.py"), *SMOKE]
    command += [f"run_dir={run_dir}", "total_frames=100000"]
    command += [f"checkpoint_interval={checkpoint_interval}"]
    return subprocess.Popen(
        [*command, *overrides],
        cwd=run_dir.parent,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _wait_for_updates(run_dir: Path, process: subprocess.Popen, timeout: float = 120) -> None:
    """Until the run has written its config and trained a little (past the random warm-up)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise AssertionError(f"training exited early:\n{process.stdout.read()}")
        if (run_dir / "config.json").is_file() and list((run_dir / "tb").glob("events*")):
            time.sleep(3.0)  # a few batches of updates
            return
        time.sleep(0.2)
    raise AssertionError("training did not start in time")


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_an_interrupt_checkpoints_and_resume_continues_from_there(tmp_path, signum):
    run_dir = tmp_path / "run"
    first = _start(run_dir)
    try:
        _wait_for_updates(run_dir, first)
        second = subprocess.run(
            [sys.executable, str(REPO / "recipes" / "sac_boots.py"), *SMOKE, f"run_dir={run_dir}"]
            + ["resume=true", "total_frames=100000"],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert second.returncode == 2 and "Traceback" not in second.stderr
        assert f"is in use by pid {first.pid}" in second.stderr
        first.send_signal(signum)
        output, _ = first.communicate(timeout=120)
    finally:
        first.kill()
    assert first.returncode == 0, output
    assert f"[{signal.Signals(signum).name}] stopped at" in output and "Traceback" not in output
    (checkpoint,) = list_checkpoints(run_dir / "checkpoints")  # none was due before the signal
    stopped_at = int(checkpoint.name.split("-")[1])
    assert 100 < stopped_at < 100000 and (checkpoint / CHECKSUMS).is_file()
    summary = _train(run_dir, "resume=true", f"total_frames={stopped_at + 50}")
    assert summary["start_frames"] == stopped_at and summary["frames"] == stopped_at + 50
    assert summary["replay_size"] == stopped_at + 50
    # the updates an interrupt skipped are made up: as many as an unbroken run (UTD 1 after
    # the smoke preset's 100 random frames)
    assert summary["updates"] == stopped_at + 50 - 100


def _intact_checkpoints(run_dir: Path) -> list[int]:
    """Steps of the checkpoints whose save finished (``checksums.json`` is written last)."""
    return [
        int(c.name.split("-")[1])
        for c in list_checkpoints(run_dir / "checkpoints")
        if (c / CHECKSUMS).is_file()
    ]


def test_a_run_killed_with_sigkill_resumes_from_its_last_checkpoint(tmp_path):
    """kill -9 runs no handler and writes no checkpoint: the resume starts from the newest
    intact one (checkpoints every 100 env steps), redoes the steps since then and ends with
    the update count of an unbroken run."""
    run_dir = tmp_path / "run"
    first = _start(run_dir, checkpoint_interval=100)
    try:
        deadline = time.monotonic() + 180
        while not [s for s in _intact_checkpoints(run_dir) if s > 100]:  # past the warm-up
            if first.poll() is not None:
                raise AssertionError(f"training exited early:\n{first.stdout.read()}")
            assert time.monotonic() < deadline, "no checkpoint in time"
            time.sleep(0.1)
        time.sleep(1.0)  # mid-training, perhaps mid-save
        first.send_signal(signal.SIGKILL)
        output, _ = first.communicate(timeout=60)
    finally:
        first.kill()
    assert first.returncode == -signal.SIGKILL
    assert "stopped at" not in output  # no handler ran
    newest = max(_intact_checkpoints(run_dir))
    total = newest + 150
    summary = _train(run_dir, "resume=true", f"total_frames={total}")
    assert summary["resumed"] and summary["start_frames"] >= newest - 100
    assert summary["frames"] == total and summary["replay_size"] == total
    # UTD 1 after the smoke preset's 100 random frames, as many as an unbroken run
    unbroken = _train(tmp_path / "unbroken", f"total_frames={total}")
    assert summary["updates"] == unbroken["updates"] == total - 100


def test_updates_skipped_by_a_stop_are_owed_until_done():
    from types import SimpleNamespace

    from boots_trl.training.run import OnlineRun

    run = SimpleNamespace(state={"frames": 0}, cfg=SimpleNamespace(init_random_frames=100))
    run.count = lambda schedule, n=1: OnlineRun.count(run, schedule, n)
    done = 0
    for batch in range(8):  # 50 frames a batch at 1.5 updates per frame
        run.state["frames"] += 50
        owed = OnlineRun.due(run, "sac", 50, 1.5)
        made = owed if batch != 3 else owed // 3  # a stop during the fourth batch's updates
        run.count("sac", made)
        done += made
    assert done == 1.5 * (400 - 100)  # the fifth batch made up the third of the fourth's
    resumed = SimpleNamespace(state={"frames": 250}, cfg=run.cfg)  # a checkpoint without
    assert OnlineRun.due(resumed, "sac", 50, 1.0) == 50  # counters: assumed up to date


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
    with pytest.raises(ConfigError, match=r"a_file/run cannot be written \(Not a directory\)"):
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


def test_a_full_disk_while_checkpointing_gives_one_line_and_keeps_the_old_checkpoints(
    finished_run, tmp_path, monkeypatch
):
    import errno

    from torchrl.checkpoint import CheckpointRotation

    run_dir = _copy(finished_run, tmp_path)
    real_save = CheckpointRotation.save

    def full_disk(self, *args, **kwargs):
        (Path(self.directory) / ".checkpoint-000000000300.stage-00ff").mkdir()
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(CheckpointRotation, "save", full_disk)
    with pytest.raises(ConfigError, match=r"at 300 env steps failed \(No space left on device\)"):
        _train(run_dir, "resume=true", "total_frames=300")
    checkpoints = run_dir / "checkpoints"
    assert sorted(p.name for p in list_checkpoints(checkpoints)) == [
        "checkpoint-000000000100",
        "checkpoint-000000000200",
    ]
    assert not list(checkpoints.glob(".checkpoint-*"))  # the half-written save is gone
    monkeypatch.setattr(CheckpointRotation, "save", real_save)
    assert _train(run_dir, "resume=true", "total_frames=300")["frames"] == 300


def test_the_same_command_gives_the_same_bits_checkpoint_rng_included(tmp_path):
    """Two runs of one command: every checkpoint file identical (weights, optimisers, replay,
    the global torch / numpy / Python RNG states), after numpy's global generator has been
    disturbed between them."""
    import numpy as np

    checksums = []
    for name in ("a", "b"):
        np.random.seed(int(time.time_ns() % 2**32))  # whatever state the process was in
        np.random.rand(7)
        _train(tmp_path / name)
        newest = list_checkpoints(tmp_path / name / "checkpoints")[0]
        files = json.loads((newest / CHECKSUMS).read_text())
        # the config holds the run_dir, the manifest the save time: everything else must match
        files.pop("manifest.json")
        files.pop("components/0000-config/value.json")
        checksums.append(files)
    assert checksums[0] == checksums[1]
    assert any("rng" in path for path in checksums[0]), sorted(checksums[0])


def test_checkpoints_at_multiples_of_keep_every_outlive_the_rotation(tmp_path):
    """``checkpoint_keep_every=200``: the rotation keeps the last two (300, 400); 200 and 400
    stay in ``kept/`` (hard links: same inodes as long as the original exists), and a kept
    checkpoint loads like any other (``load_run(frames=200)``, the ablation's
    ``checkpoint_frames``)."""
    from boots_trl.experiments.ablation_config import AblationConfig, validate
    from boots_trl.training import load_run

    run_dir = tmp_path / "run"
    _train(run_dir, "total_frames=400", "checkpoint_keep_every=200")
    rotated = [p.name for p in list_checkpoints(run_dir / "checkpoints")]
    kept = [p.name for p in list_checkpoints(run_dir / "kept")]
    assert rotated == ["checkpoint-000000000400", "checkpoint-000000000300"]
    assert kept == ["checkpoint-000000000400", "checkpoint-000000000200"]
    original = run_dir / "checkpoints" / kept[0] / CHECKSUMS
    assert (run_dir / "kept" / kept[0] / CHECKSUMS).stat().st_ino == original.stat().st_ino
    assert load_run(run_dir, frames=200).state["frames"] == 200
    validate(AblationConfig(runs=(str(run_dir),), checkpoint_frames=200))
    with pytest.raises(ConfigError, match="checkpoint_keep_every must be >= 0"):
        _train(tmp_path / "other", "checkpoint_keep_every=-1")
