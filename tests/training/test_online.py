"""The online trainer (`boots_trl/training/online.py`): an interrupt checkpoints and
resume continues from there, kill -9 resumes from the last intact checkpoint, a resumed
run logs no TensorBoard step twice, the same command gives the same bits."""

from __future__ import annotations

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

from boots_trl.training.checkpoints import CHECKSUMS, list_checkpoints
from tests.training.helpers import SMOKE, _train

REPO = Path(__file__).resolve().parents[2]


def _scalar_steps(run_dir: Path) -> dict[str, list[int]]:
    events = EventAccumulator(str(run_dir))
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


def test_a_run_with_its_events_in_tb_keeps_them_there_on_resume(tmp_path):
    """Runs made when the events lived in ``<run_dir>/tb`` resume into that TensorBoard run:
    one curve, no second run in the run directory itself."""
    run_dir = tmp_path / "run"
    _train(run_dir, "total_frames=200", "eval.interval=100")
    (run_dir / "tb").mkdir()
    for events in run_dir.glob("events.out.tfevents.*"):  # the older layout
        events.rename(run_dir / "tb" / events.name)
    _train(run_dir, "resume=true", "total_frames=300", "eval.interval=100")
    assert not list(run_dir.glob("events.out.tfevents.*"))
    assert _scalar_steps(run_dir / "tb")["eval/policy_return"] == [100, 200, 300]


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
        if (run_dir / "config.json").is_file() and list(run_dir.glob("events*")):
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
        # the config holds the run_dir, the manifest the save time, the run state the wall
        # time trained (compared without it): everything else must match
        files.pop("manifest.json")
        files.pop("components/0000-config/value.json")
        state = files.pop("components/0009-run_state/value.json") and json.loads(
            (newest / "components/0009-run_state/value.json").read_text()
        )
        assert state.pop("train_seconds") > 0
        checksums.append({**files, "run_state": state})
    assert checksums[0] == checksums[1]
    assert any("rng" in path for path in checksums[0]), sorted(checksums[0])
