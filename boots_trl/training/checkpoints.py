"""Checkpoints that are verified before they are loaded and scale with the data they hold.

On top of ``torchrl.checkpoint`` (atomic publish of a checkpoint folder, rotation):

- :class:`VerifiedRunCheckpointer` writes ``checksums.json`` (size and SHA-256 of every file)
  into each checkpoint *after* its data, as the last step of a save;
- :func:`newest_intact_checkpoint` walks the checkpoints newest first, names every damaged
  one (missing or truncated file, changed bytes, no checksums) and returns the newest intact
  one, so a resume never loads a corrupt file;
- :class:`FilledReplayBuffer` saves a replay buffer at its filled size (not its capacity),
  with the writer's cursor, and restores it exactly;
- :class:`RunStateAdapter` saves the run's :class:`~boots_trl.training.run.RunState` as the
  JSON object a plain dict was saved as, and restores it in place;
- :func:`remove_stale_staging` deletes what a killed save leaves behind.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict
from torchrl.checkpoint import JSONCheckpointAdapter, RunCheckpointer
from torchrl.data import ReplayBuffer

from boots_trl.compat import OLD_REPLAY_COMPONENT
from boots_trl.config import ConfigError, report_to_stderr
from boots_trl.training.run import RunState

CHECKSUMS = "checksums.json"
DAMAGED = ".damaged"  # suffix of a quarantined checkpoint folder
PREFIX = "checkpoint-"
# what torchrl.checkpoint stages next to a checkpoint while writing or replacing it
STALE_PATTERNS = (".checkpoint-*.stage-*", ".checkpoint-*.backup-*", ".checkpoint-*.archive-*")
STALE_PATTERNS += (".delete-*",)


class CheckpointDamaged(RuntimeError):
    """A checkpoint whose files do not match its checksums."""


def file_digest(path: Path, chunk: int = 1 << 20) -> str:
    """SHA-256 of a file, read in chunks."""
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        while block := handle.read(chunk):
            digest.update(block)
    return digest.hexdigest()


def checkpoint_files(checkpoint: Path) -> list[Path]:
    """Every data file of a checkpoint folder (the checksums file excluded), sorted."""
    return sorted(p for p in checkpoint.rglob("*") if p.is_file() and p.name != CHECKSUMS)


def write_checksums(checkpoint: Path) -> None:
    """``checksums.json``: size and SHA-256 of each file, written atomically and last."""
    records = {
        p.relative_to(checkpoint).as_posix(): {"size": p.stat().st_size, "sha256": file_digest(p)}
        for p in checkpoint_files(checkpoint)
    }
    temp = checkpoint / f".{CHECKSUMS}.tmp"
    temp.write_text(json.dumps(records, indent=1, sort_keys=True))
    os.replace(temp, checkpoint / CHECKSUMS)


def verify_checksums(checkpoint: Path) -> None:
    """Raise :class:`CheckpointDamaged` naming the first problem found."""
    path = checkpoint / CHECKSUMS
    if not path.is_file():
        raise CheckpointDamaged(f"{checkpoint.name}: no {CHECKSUMS} (the save did not finish)")
    try:
        records = json.loads(path.read_text())
    except json.JSONDecodeError:
        raise CheckpointDamaged(f"{checkpoint.name}: {CHECKSUMS} is not valid JSON") from None
    present = {p.relative_to(checkpoint).as_posix() for p in checkpoint_files(checkpoint)}
    for name, record in sorted(records.items()):
        file = checkpoint / name
        if name not in present:
            raise CheckpointDamaged(f"{checkpoint.name}: {name} is missing")
        size = file.stat().st_size
        if size != record["size"]:
            raise CheckpointDamaged(
                f"{checkpoint.name}: {name} has {size} bytes, {record['size']} were written"
            )
        if file_digest(file) != record["sha256"]:
            raise CheckpointDamaged(f"{checkpoint.name}: {name} does not match its checksum")
    extra = sorted(present - set(records))
    if extra:
        raise CheckpointDamaged(f"{checkpoint.name}: files not in {CHECKSUMS}: {extra}")


def checkpoint_step(path: Path) -> int | None:
    """The step of a ``checkpoint-<step>`` folder (None for anything else)."""
    name = path.name
    if not name.startswith(PREFIX) or not name[len(PREFIX) :].isdigit():
        return None
    return int(name[len(PREFIX) :])


def list_checkpoints(directory: Path) -> list[Path]:
    """``checkpoint-<step>`` folders of ``directory``, newest step first."""
    if not directory.is_dir():
        return []
    found = [p for p in directory.iterdir() if p.is_dir() and checkpoint_step(p) is not None]
    return sorted(found, key=checkpoint_step, reverse=True)


def written_before_checksums(checkpoint: Path) -> bool:
    """A checkpoint of an earlier boots_trl (TorchRL's full replay dump, no checksums)."""
    try:
        components = json.loads((checkpoint / "manifest.json").read_text())["components"]
    except (OSError, ValueError, KeyError):
        return False
    return OLD_REPLAY_COMPONENT in components and not (checkpoint / CHECKSUMS).exists()


def newest_intact_checkpoint(
    directory: Path, report: Callable[[str], None] | None = None, quarantine: bool = False
) -> Path | None:
    """The newest checkpoint whose checksums match; ``report`` names each damaged one.

    ``quarantine`` (the run's writer only) renames a damaged checkpoint to
    ``<name>.damaged``: kept for inspection, never loaded, never overwritten or pruned by the
    rotation. Checkpoints written before checksums existed (runs of earlier versions) are
    loaded with a note, since nothing can verify them.
    """
    if report is None:
        report = report_to_stderr
    for checkpoint in list_checkpoints(directory):
        if written_before_checksums(checkpoint):
            report(f"{checkpoint.name} predates checksums: loaded unverified")
            return checkpoint
        try:
            verify_checksums(checkpoint)
        except CheckpointDamaged as error:
            note = ""
            if quarantine:
                checkpoint.rename(checkpoint.with_name(f"{checkpoint.name}{DAMAGED}"))
                note = f" (kept as {checkpoint.name}{DAMAGED})"
            report(f"checkpoint damaged, not loaded: {error}{note}")
            continue
        return checkpoint
    return None


def checkpoint_at(directory: Path, frames: int) -> Path:
    """The intact ``checkpoint-<frames>`` of ``directory``; errors name what exists instead."""
    found = {checkpoint_step(p): p for p in list_checkpoints(directory.parent / KEPT)}
    found.update({checkpoint_step(p): p for p in list_checkpoints(directory)})
    if frames not in found:
        raise FileNotFoundError(
            f"no checkpoint at {frames} env steps under {directory}; it holds "
            f"{sorted(found) or 'none'}"
        )
    checkpoint = found[frames]
    if not written_before_checksums(checkpoint):
        verify_checksums(checkpoint)
    return checkpoint


def remove_stale_staging(directory: Path) -> list[str]:
    """Delete the staging / backup / delete folders a killed save left; their names."""
    if not directory.is_dir():
        return []
    removed = []
    for pattern in STALE_PATTERNS:
        for path in directory.glob(pattern):
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink(missing_ok=True)
            removed.append(path.name)
    return sorted(removed)


class CheckpointSaveError(ConfigError):
    """A checkpoint could not be written (printed as one line by the CLI)."""


KEPT = "kept"  # <run_dir>/kept/: checkpoints kept beyond the rotation (checkpoint_keep_every)


def keep_checkpoint(checkpoint: Path) -> Path:
    """Hard-link a written checkpoint into ``<run_dir>/kept/`` (no copy, no extra space while
    the rotation keeps the original); the kept folder's path."""
    target = checkpoint.parent.parent / KEPT / checkpoint.name
    if target.exists():
        return target
    staging = target.with_name(f".{target.name}.stage")
    shutil.rmtree(staging, ignore_errors=True)
    shutil.copytree(checkpoint, staging, copy_function=os.link)
    staging.rename(target)
    return target


class VerifiedRunCheckpointer(RunCheckpointer):
    """``RunCheckpointer`` whose saves end with ``checksums.json`` (see module docstring),
    written when ``step`` reaches a multiple of ``interval`` (not ``interval`` after the last
    save, so a run resumed from a checkpoint written off the schedule, e.g. at a SIGTERM, is
    back on it at once); ``keep_every > 0`` also saves at, and keeps, the multiples of
    ``keep_every`` (:func:`keep_checkpoint`)."""

    def __init__(self, *args: Any, keep_every: int = 0, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.keep_every = keep_every

    def save(self, step: int, *, force: bool = False) -> Path | None:
        """Save as ``RunCheckpointer`` does, then write the checksums (last).

        A failed write (disk full, folder gone read-only) raises :class:`CheckpointSaveError`,
        one line, after removing the half-written staging folder; the earlier checkpoints are
        untouched, so ``resume=true`` continues from the newest of them.
        """
        previous = self._last_step
        due = force or step // self.interval > previous // self.interval
        keep = bool(self.keep_every) and step % self.keep_every == 0
        if not (due or keep and step != previous):
            return None
        try:
            path = super().save(step, force=True)
            if path is not None:
                write_checksums(Path(path))
                if keep:
                    keep_checkpoint(Path(path))
        except OSError as error:
            directory = getattr(self.rotation, "directory", None)
            if directory is not None:
                remove_stale_staging(Path(directory))
            raise CheckpointSaveError(
                f"saving the checkpoint at {step} env steps failed ({error.strerror or error}); "
                "the checkpoints written before are intact: free space and continue with "
                "resume=true"
            ) from None
        return path


class FilledReplayBuffer:
    """Checkpoint component saving ``buffer``'s filled part and its writer state.

    TorchRL's own replay-buffer dump writes the whole preallocated storage (1e6 transitions
    for a 200-transition run); this writes ``storage[:len(buffer)]`` and restores it into an
    empty buffer of the same capacity, with the write cursor, so sampling and the order of
    the storage are exactly as saved.
    """

    def __init__(self, buffer: ReplayBuffer) -> None:
        self.buffer = buffer

    def state_dict(self) -> dict[str, Any]:
        """The filled transitions (flat keys) and the writer's cursor."""
        size = len(self.buffer)
        data = {}
        if size:
            filled = self.buffer.storage[:size]
            data = {k: v.clone() for k, v in filled.flatten_keys("/").items(True, True)}
        return {"size": size, "data": data, "writer": dict(self.buffer.writer.state_dict())}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Refill an empty buffer with the saved transitions and cursor."""
        if len(self.buffer):
            raise RuntimeError(
                f"FilledReplayBuffer restores into an empty buffer; this one holds "
                f"{len(self.buffer)} transitions"
            )
        size = int(state["size"])
        if size:
            flat = TensorDict(dict(state["data"]), batch_size=[size])
            device = getattr(self.buffer.storage, "device", None)
            data = flat.unflatten_keys("/")
            self.buffer.extend(data.to(device) if device not in (None, "auto") else data)
        self.buffer.writer.load_state_dict(
            {
                k: int(v) if isinstance(v, (int, torch.Tensor)) else v
                for k, v in state["writer"].items()
            }
        )


class RunStateAdapter(JSONCheckpointAdapter):
    """TorchRL's JSON adapter for a :class:`~boots_trl.training.run.RunState`: the checkpoint
    holds :meth:`~boots_trl.training.run.RunState.to_dict` (the same ``value.json`` and
    manifest entry as the plain dict the run state was before), and a restore reads it with
    :meth:`~boots_trl.training.run.RunState.from_dict` into the run's own state."""

    def save(self, component: RunState, path: Path, *, args: tuple, kwargs: dict) -> RunState:
        super().save(component.to_dict(), path, args=args, kwargs=kwargs)
        return component

    def load(self, component: RunState, path: Path, **options: Any) -> RunState:
        stored = super().load({}, path, **options)
        component.restore(RunState.from_dict(stored))
        return component
