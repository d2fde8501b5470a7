"""Verified checkpoints (`boots_trl/training/checkpoints.py`): a damaged one is skipped
for the newest intact one, stale staging folders go, a full disk keeps the old ones,
checkpoints scale with the data, some outlive the rotation, and the run state is saved as
it was before it was a `RunState` (older checkpoints resume)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from boots_trl.config import ConfigError
from boots_trl.training.checkpoints import CHECKSUMS, list_checkpoints, write_checksums
from tests.training.helpers import _copy, _snapshot, _train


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
    assert load_run(run_dir, frames=200).state.frames == 200
    validate(AblationConfig(runs=(str(run_dir),), checkpoint_frames=200))
    with pytest.raises(ConfigError, match="checkpoint_keep_every must be >= 0"):
        _train(tmp_path / "other", "checkpoint_keep_every=-1")
    with pytest.raises(ConfigError, match="must be a multiple of frames_per_batch=50"):
        _train(tmp_path / "other", "checkpoint_keep_every=120")


def test_a_run_resumed_off_the_checkpoint_schedule_is_back_on_it(tmp_path):
    """A run stopped at 250 env steps (its final checkpoint off the 100-step schedule) and
    resumed to 400 checkpoints at 300 and 400, not 350, and keeps 400 as a multiple of 200."""
    run_dir = tmp_path / "run"
    _train(run_dir, "total_frames=250", "checkpoint_keep_every=200", "eval.interval=1000")
    steps = [p.name for p in list_checkpoints(run_dir / "checkpoints")]
    assert steps == ["checkpoint-000000000250", "checkpoint-000000000200"]
    stopped = list_checkpoints(run_dir / "checkpoints")[0]
    before = json.loads(_run_state_file(stopped).read_text())["train_seconds"]
    _train(run_dir, "total_frames=400", "checkpoint_keep_every=200", "eval.interval=1000",
           "resume=true")  # fmt: skip
    newest = list_checkpoints(run_dir / "checkpoints")
    steps = [p.name for p in newest]
    assert steps == ["checkpoint-000000000400", "checkpoint-000000000300"]
    # the training clock goes on from the checkpoint's: the wall time of both processes
    assert json.loads(_run_state_file(newest[0]).read_text())["train_seconds"] > before > 0
    kept = [p.name for p in list_checkpoints(run_dir / "kept")]
    assert kept == ["checkpoint-000000000400", "checkpoint-000000000200"]


# the smoke run's run_state/value.json at 200 env steps, written by the code before the run
# state was a RunState (a plain dict, commit 710f829): the same command writes the same keys
# and values, and the training's wall time beside them
RUN_STATE_BEFORE = """{
  "episodes": 2,
  "evals": 1,
  "frames": 200,
  "updates": 100,
  "updates_model": 20,
  "updates_sac": 100
}"""


def _run_state_file(checkpoint: Path) -> Path:
    return next((checkpoint / "components").glob("*-run_state")) / "value.json"


def test_the_run_state_is_saved_as_before_and_an_older_checkpoint_resumes(finished_run, tmp_path):
    run_dir = _copy(finished_run, tmp_path)
    newest = list_checkpoints(run_dir / "checkpoints")[0]
    saved = json.loads(_run_state_file(newest).read_text())
    assert saved.pop("train_seconds") > 0  # the one key added since: the training's wall time
    assert saved == json.loads(RUN_STATE_BEFORE)
    manifest = json.loads((newest / "manifest.json").read_text())["components"]["run_state"]
    assert (manifest["adapter"], manifest["adapter_version"]) == ("torchrl.json", 1)
    # a checkpoint saved before the schedules' update counters existed
    older = {"episodes": 2, "evals": 1, "frames": 200, "updates": 100}
    _run_state_file(newest).write_text(json.dumps(older, indent=2, sort_keys=True))
    (newest / CHECKSUMS).unlink()
    write_checksums(newest)
    summary = _train(run_dir, "resume=true", "total_frames=300")
    assert summary["resumed"] and summary["start_frames"] == 200 and summary["frames"] == 300
    assert summary["updates"] == 300 - 100  # as an unbroken run: UTD 1 after 100 random
    state = json.loads(_run_state_file(list_checkpoints(run_dir / "checkpoints")[0]).read_text())
    assert state["frames"] == 300 and state["updates_sac"] == 200 and state["evals"] == 1
    # the older checkpoint did not record its training time: the run's events give it, so the
    # clock counts the earlier process too, not this one alone
    from boots_trl.training.run_dir import training_seconds

    earlier = training_seconds(run_dir, up_to=200)
    assert earlier and state["train_seconds"] > earlier  # alone, this process ran ~1 s
