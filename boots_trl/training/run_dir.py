"""What a run directory holds besides checkpoints: the resolved config, and loading a run back.

``<run_dir>/config.json`` = ``{"schema_version", "recipe": name, "config": resolved config}``,
written atomically (temp file + rename) by every run and read back in today's form
(:mod:`boots_trl.compat`); :func:`load_run` rebuilds any run from it and its newest checkpoint.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

from boots_trl.compat import OLD_TB_DIR, SchemaError, stamp, upgrade, upgrade_run_config
from boots_trl.config import ConfigError, check_output_path, config_to_dict, report_to_stderr
from boots_trl.training.config import expand_run_dir

CONFIG_FILE = "config.json"
EVALUATIONS_FILE = "evaluations.json"  # every evaluation's episodes, rewritten after each
SPEED_TAG = "train/env_steps_per_second"  # the trainer logs it after every collected batch


def is_bundle(path: str | Path) -> bool:
    """Whether ``path`` is a bundle folder (its config.json has a ``bundle`` section)."""
    config = Path(path) / CONFIG_FILE
    if not config.is_file():
        return False
    try:
        return "bundle" in json.loads(config.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False


def write_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temp file and a rename (never half a file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    temp.write_text(text)
    os.replace(temp, path)


def save_config(cfg: object, recipe: str) -> None:
    """Write ``run_dir/config.json`` (read back by :func:`load_run`)."""
    payload = stamp({"recipe": recipe, "config": config_to_dict(cfg)})
    write_atomic(Path(cfg.run_dir) / CONFIG_FILE, json.dumps(payload, indent=1))


# ---------------------------------------------------------------- one run per directory
# settings that change what a checkpoint means: a resume with other values is refused
FIXED_KEYS = (
    "env",
    "seed",
    "buffer_size",
    "position_blind_agent",
    "agent_ignored_groups",
    "sac.actor_cells",
    "sac.qvalue_cells",
    "sac.fixed_alpha",
    "model.kind",
    "model.cells",
    "model.fixup_units",
    "model.fixup_blocks",
    "model.normalize_action",
    "model.ensemble_members",
    "model.ensemble_hidden",
    "model.ensemble_layers",
)
LOCK_FILE = ".lock"
EVENTS_GLOB = "events.out.tfevents.*"
RUN_MARKERS = (CONFIG_FILE, "checkpoints", OLD_TB_DIR)


def tensorboard_dir(run_dir: str | Path) -> Path:
    """The folder of a run's TensorBoard events: the run directory itself (over a parent
    folder, TensorBoard then names the run after it: ``HalfCheetah__sac_boots__s0``), or
    ``<run_dir>/tb`` for a run that was started with its events there (resumed runs continue
    their curves in the same TensorBoard run)."""
    run_dir = Path(run_dir)
    old = run_dir / OLD_TB_DIR
    return old if old.is_dir() and any(old.glob(EVENTS_GLOB)) else run_dir


class RunDirError(ConfigError):
    """A run directory that cannot be used as asked (printed as one line by the CLI)."""


def holds_a_run(run_dir: Path) -> bool:
    """Whether ``run_dir`` already holds (part of) a training run."""
    return any((run_dir / marker).exists() for marker in RUN_MARKERS) or any(
        run_dir.glob(EVENTS_GLOB)
    )


def next_free_run_dir(run_dir: Path) -> Path:
    """``<run_dir>_1``, ``<run_dir>_2``, ...: the first that holds no run."""
    index = 1
    while holds_a_run(run_dir.with_name(f"{run_dir.name}_{index}")):
        index += 1
    return run_dir.with_name(f"{run_dir.name}_{index}")


_MISSING = object()  # a key an older config.json lacks


def _value(config: dict, dotted: str) -> object:
    node: object = config
    for part in dotted.split("."):
        if isinstance(node, dict) and part not in node:
            return _MISSING
        node = node.get(part) if isinstance(node, dict) else None
    return list(node) if isinstance(node, (list, tuple)) else node


def read_config_json(path: Path) -> dict:
    """``config.json`` as written by :func:`save_config` (or a bundle), in today's form
    (:func:`boots_trl.compat.upgrade`); a ``RunDirError`` names a bad one."""
    try:
        stored = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise RunDirError(f"{path} cannot be read as a run's config ({error})") from None
    if not isinstance(stored, dict) or not isinstance(stored.get("config"), dict):
        raise RunDirError(f"{path} is not a run's config (no 'config' object)")
    try:
        return upgrade(stored, str(path))
    except SchemaError as error:
        raise RunDirError(str(error)) from None


def checkpoint_config(checkpoint: Path) -> dict | None:
    """The resolved config a checkpoint was saved with, in today's keys (``None`` when it
    holds none)."""
    try:
        manifest = json.loads((checkpoint / "manifest.json").read_text())
        folder = manifest["components"]["config"]["path"]
        return upgrade_run_config(json.loads((checkpoint / folder / "value.json").read_text()))
    except (OSError, KeyError, TypeError, ValueError):  # SchemaError included
        return None


def changed_fixed_keys(old: dict, new: dict, defaults: dict) -> list[str]:
    """``"key: old -> new"`` for each of :data:`FIXED_KEYS` that differs (a key ``old``
    lacks held its value in ``defaults``)."""

    def was(key: str) -> object:
        value = _value(old, key)
        return _value(defaults, key) if value is _MISSING else value

    return [
        f"{key}: {was(key)!r} -> {_value(new, key)!r}"
        for key in FIXED_KEYS
        if _value(new, key) is not _MISSING and was(key) != _value(new, key)
    ]


def check_checkpoint_matches(config: dict, defaults: dict, checkpoint: Path, where: str) -> None:
    """Refuse a config (``config.json``'s, edited by hand, or a resume's) whose
    :data:`FIXED_KEYS` differ from those the checkpoint was written with: its networks and
    buffer would not fit."""
    saved = checkpoint_config(checkpoint)
    if saved is None:
        return
    changed = changed_fixed_keys(saved, config, defaults)
    if changed:
        raise RunDirError(
            f"{where}: the checkpoint {checkpoint.name} was written with other settings ("
            + "; ".join(changed)
            + ") than config.json gives: was config.json edited? Restore the values the "
            "checkpoint was written with"
        )


def check_resume_compatible(cfg: object, recipe: str, run_dir: Path) -> None:
    """Refuse a resume whose settings change what the stored run means, naming each key."""
    path = run_dir / CONFIG_FILE
    if not path.is_file():
        raise RunDirError(f"resume=true but {path} is missing: {run_dir} holds no run to resume")
    stored = read_config_json(path)
    if stored.get("recipe") != recipe:
        raise RunDirError(
            f"resume=true: {run_dir} holds a {stored.get('recipe')!r} run, not {recipe!r}"
        )
    new = config_to_dict(cfg)
    defaults = config_to_dict(type(cfg)())  # what a key an older config.json lacks held
    changed = changed_fixed_keys(stored["config"], new, defaults)
    if changed:
        raise RunDirError(
            f"resume=true with settings that change what the run in {run_dir} means ("
            + "; ".join(changed)
            + "): resume with the settings it was started with (its config.json), or start a "
            "new run_dir"
        )


class RunLock:
    """An exclusive ``flock`` on ``<run_dir>/.lock``, held while the run lives.

    The OS drops the lock when the process dies, so a crashed run never blocks the next one;
    the file records who holds it, for the message a second process gets.
    """

    def __init__(self, run_dir: Path) -> None:
        import fcntl
        import socket
        import time

        if run_dir.exists() and not run_dir.is_dir():
            raise RunDirError(f"run_dir {run_dir} is a file, not a directory: pick another run_dir")
        self.path = run_dir / LOCK_FILE
        try:
            run_dir.mkdir(parents=True, exist_ok=True)
            self._handle = self.path.open("a+")
        except OSError as error:
            raise RunDirError(
                f"run_dir {run_dir} cannot be written ({error.strerror}): pick a writable run_dir"
            ) from None
        try:
            fcntl.flock(self._handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._handle.seek(0)
            holder = self._handle.read().strip() or "another process"
            self._handle.close()
            raise RunDirError(
                f"run_dir {run_dir} is in use by {holder}; one process per run directory"
            ) from None
        self._handle.seek(0)
        self._handle.truncate()
        stamp = time.strftime("%Y-%m-%d %H:%M:%S")
        self._handle.write(f"pid {os.getpid()} on {socket.gethostname()} since {stamp}")
        self._handle.flush()

    def release(self) -> None:
        """Drop the lock (also dropped by the OS when the process ends)."""
        if not self._handle.closed:
            self._handle.close()


def prepare_run_dir(
    cfg: object, recipe: str, report=report_to_stderr
) -> tuple[object, RunLock, Path | None]:
    """Claim ``cfg.run_dir`` for one run before anything is built or written.

    A fresh run refuses a directory that holds a run (or, with
    ``if_run_dir_exists=new``, moves to the next free ``<run_dir>_<n>``); a resume checks the
    stored config, removes stale staging folders of a killed save and picks the newest
    checkpoint whose checksums match. ``{env}``, ``{recipe}`` and ``{seed}`` in ``run_dir``
    are filled in first (the default: ``outputs/<Env>__<recipe>__s<seed>``). Returns ``(cfg,
    lock, checkpoint to resume or None)``.
    """
    from boots_trl.training.checkpoints import (
        checkpoint_step,
        newest_intact_checkpoint,
        remove_stale_staging,
    )

    cfg = dataclasses.replace(cfg, run_dir=expand_run_dir(cfg, recipe))
    run_dir = Path(cfg.run_dir)
    if is_bundle(run_dir):
        raise RunDirError(
            f"run_dir {run_dir} is an evaluation bundle (agent and model only: no replay buffer, "
            "no optimiser state), so it cannot be trained or resumed: evaluate it with load_run "
            "or boots_ablation.py runs=[...], or train in a new run_dir"
        )
    check_output_path(run_dir, "run_dir", folders=("tb", "checkpoints"))  # before any training
    if cfg.resume and not (run_dir / CONFIG_FILE).is_file():  # before the lock creates it
        raise RunDirError(
            f"resume=true but {run_dir / CONFIG_FILE} is missing: {run_dir} holds no run to "
            "resume (start it with resume=false)"
        )
    if not cfg.resume and holds_a_run(run_dir):
        if cfg.if_run_dir_exists != "new":
            raise RunDirError(
                f"run_dir {run_dir} already holds a run: continue it with resume=true, pick "
                "another run_dir, or pass if_run_dir_exists=new for a numbered new directory"
            )
        run_dir = next_free_run_dir(run_dir)
        report(f"run_dir holds a run: this run goes to {run_dir}")
        cfg = dataclasses.replace(cfg, run_dir=str(run_dir))
    lock = RunLock(run_dir)
    try:
        checkpoints = run_dir / "checkpoints"
        removed = remove_stale_staging(checkpoints)
        if removed:
            report(f"removed {len(removed)} stale staging folder(s) of a killed save: {removed}")
        if not cfg.resume:
            return cfg, lock, None
        check_resume_compatible(cfg, recipe, run_dir)
        resume_from = newest_intact_checkpoint(checkpoints, report, quarantine=True)
        if resume_from is None:
            raise RunDirError(f"resume=true but {checkpoints} holds no intact checkpoint")
        frames = checkpoint_step(resume_from) or 0
        if cfg.total_frames < frames:  # config.json would claim a budget the run is past
            raise RunDirError(
                f"resume=true with total_frames={cfg.total_frames}, but the run in {run_dir} "
                f"is at {frames} env steps: give total_frames >= {frames}"
            )
        return cfg, lock, resume_from
    except BaseException:
        lock.release()
        raise


def training_seconds(run_dir: str | Path, up_to: int | None = None) -> float | None:
    """Wall seconds a run spent training (to ``up_to`` env steps): per process (one events
    file each) the span of its per-batch speed events, summed, so the time between a stop and
    its resume is not counted; ``None`` for a run without them."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    spans = []
    for path in sorted(tensorboard_dir(run_dir).glob("events.out.tfevents.*")):
        events = EventAccumulator(str(path), size_guidance={"scalars": 0})
        events.Reload()
        if SPEED_TAG not in events.Tags()["scalars"]:
            continue
        speeds = events.Scalars(SPEED_TAG)
        stamps = [e.wall_time for e in speeds if up_to is None or e.step <= up_to]
        if stamps:
            spans.append(max(stamps) - min(stamps))
    return round(sum(spans), 1) if spans else None


def run_started(run_dir: str | Path) -> str | None:
    """When a run began, ``YYYY-MM-DD HH:MM UTC``: the stamp TensorBoard writes into the name
    of its first events file (``events.out.tfevents.<unix time>.<host>...``); ``None`` for a run
    without one. With the seed it names the training run a bundle came from."""
    import datetime

    stamps = []
    for path in tensorboard_dir(run_dir).glob(EVENTS_GLOB):
        field = path.name.split(".")[3:4]
        if field and field[0].isdigit():
            stamps.append(int(field[0]))
    if not stamps:
        return None
    started = datetime.datetime.fromtimestamp(min(stamps), tz=datetime.timezone.utc)
    return started.strftime("%Y-%m-%d %H:%M UTC")
