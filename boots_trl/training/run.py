"""What a training run holds: :class:`OnlineRun` (built by ``online.build_run``, saved by its
checkpoint, passed to the algorithm's update and to the evaluation) and its counters,
:class:`RunState`."""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from torchrl.checkpoint import RunCheckpointer, StopOnSignal
from torchrl.data import ReplayBuffer
from torchrl.envs import EnvBase

from boots_trl.agents.sac import SACAgent
from boots_trl.training.config import SacBootsConfig

UPDATES_PREFIX = "updates_"  # a schedule's counter in the checkpoint: updates_<schedule>


@dataclass
class RunState:
    """The counters a training run checkpoints (``run_state`` in each checkpoint).

    On disk: one JSON object, ``{"frames", "updates", "evals", "episodes"}`` plus, once they
    exist, ``"warmed_up"``, ``"model_rounds"`` (MBPO), ``"train_seconds"`` (the training's wall
    time over every process that ran it) and a ``"updates_<schedule>"`` counter
    per update schedule (:meth:`OnlineRun.due`); :meth:`to_dict` writes that form and
    :meth:`from_dict` reads it, including checkpoints saved before a key existed."""

    frames: int = 0  # env steps collected
    updates: int = 0  # SAC updates made (every schedule's)
    evals: int = 0  # evaluations made (``frames // eval.interval`` at the last)
    episodes: int = 0  # training episodes finished
    warmed_up: bool = False  # the random warm-up ended (``before_updates`` ran)
    model_rounds: int | None = None  # MBPO: model rounds made (None: none yet)
    # wall seconds in the training loop, summed over resumes (None: not known, a resumed
    # checkpoint from before runs recorded it, with no TensorBoard events left to read it from)
    train_seconds: float | None = 0.0
    # per schedule: the updates made, absent for a checkpoint saved before the counters
    schedule_updates: dict[str, int] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The checkpoint's JSON form (keys that did not exist yet stay absent)."""
        data: dict[str, Any] = {
            "frames": self.frames,
            "updates": self.updates,
            "evals": self.evals,
            "episodes": self.episodes,
        }
        if self.warmed_up:
            data["warmed_up"] = True
        if self.model_rounds is not None:
            data["model_rounds"] = self.model_rounds
        if self.train_seconds:
            data["train_seconds"] = round(self.train_seconds, 1)
        data.update({UPDATES_PREFIX + k: v for k, v in self.schedule_updates.items()})
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RunState:
        """The state of a checkpoint's ``run_state`` (``ValueError`` naming an unknown key)."""
        values = dict(data)
        schedules = {
            key.removeprefix(UPDATES_PREFIX): int(values.pop(key))
            for key in list(values)
            if key.startswith(UPDATES_PREFIX)
        }
        known = {"frames", "updates", "evals", "episodes", "warmed_up", "model_rounds",
                 "train_seconds"}  # fmt: skip
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(
                f"run_state has unknown key(s) {unknown}; valid: {sorted(known)} and "
                f"{UPDATES_PREFIX}<schedule>"
            )
        return cls(**values, schedule_updates=schedules)

    def restore(self, other: RunState) -> None:
        """Take ``other``'s values in place (the checkpoint's restore: the run holds this one)."""
        for name in self.__dataclass_fields__:
            setattr(self, name, getattr(other, name))
        self.schedule_updates = dict(other.schedule_updates)  # not shared with ``other``


@dataclass
class OnlineRun:
    """Everything a training run holds (and its checkpoint saves)."""

    cfg: SacBootsConfig
    env: EnvBase
    eval_env: EnvBase
    agent: SACAgent
    model: torch.nn.Module
    model_optimizer: torch.optim.Optimizer
    buffer: ReplayBuffer
    state: RunState
    checkpointer: RunCheckpointer
    resumed: bool
    recipe: str = ""  # set by load_run: the algorithm that trained it
    bundle: Path | None = None  # set by load_bundle: the evaluation bundle it came from
    stop: StopOnSignal | None = None  # set while training: SIGINT / SIGTERM received
    logger: Any = None  # the trainer's TensorboardLogger, for what an update logs itself
    _model_logged_at: int | None = field(default=None, init=False, repr=False)  # its step

    @property
    def stopping(self) -> bool:
        """Whether a stop was requested (update loops end early, the trainer checkpoints)."""
        return self.stop is not None and self.stop.requested

    @property
    def env_name(self) -> str:
        """The MuJoCo task without its version suffix."""
        return self.cfg.env.removesuffix("-v5")

    def log_model_fit(self, fit: dict, step: int) -> None:
        """``model/val_mse`` and ``model/train_loss`` of a model fit at env step ``step``.

        Once per step: an evaluation that measures the model the training loop fit at the same
        step (MBPO's model round, ``model.steps_per_fit=0``) adds no second point; the train
        loss only when the fit took steps (NaN otherwise)."""
        if self.logger is None or step == self._model_logged_at:
            return
        self._model_logged_at = step
        if math.isfinite(fit["val_mse"]):
            self.logger.log_scalar("model/val_mse", fit["val_mse"], step)
        if math.isfinite(fit["train_loss"]):
            self.logger.log_scalar("model/train_loss", fit["train_loss"], step)

    def due(self, schedule: str, frames: int, per_frame: float) -> int:
        """Whole updates ``schedule`` owes now that ``frames`` new frames are in ``state``.

        Owed = ``floor((frames so far - init_random_frames) * per_frame)`` minus the updates
        done (``state.schedule_updates[schedule]``, saved with the checkpoint, advanced by
        :meth:`count`), so updates skipped by an interrupt are made up after a resume, and a
        resumed run makes the same number as an unbroken one."""
        done = self.state.schedule_updates
        if schedule not in done:  # a fresh run, or a checkpoint saved before the counters
            done[schedule] = updates_owed(self.state.frames - frames, self.cfg, per_frame)
        return updates_owed(self.state.frames, self.cfg, per_frame) - done[schedule]

    def updates(self, schedule: str, frames: int, per_frame: float) -> Iterator[None]:
        """Yield once per update ``schedule`` owes (:meth:`due`); after each finished update,
        count it (``state.updates`` and the schedule's counter). A stop request ends the
        loop before the next update: a resume makes up the rest, since what was done is
        counted, not what was due."""
        for _ in range(self.due(schedule, frames, per_frame)):
            if self.stopping:
                return
            yield
            self.state.updates += 1
            self.count(schedule)

    def count(self, schedule: str, updates: int = 1) -> None:
        """Record ``updates`` done on ``schedule``."""
        self.state.schedule_updates[schedule] += updates


def updates_owed(frames: int, cfg: SacBootsConfig, per_frame: float) -> int:
    """Updates a schedule of ``per_frame`` updates per frame owes after ``frames`` frames."""
    return math.floor(max(0, frames - cfg.init_random_frames) * per_frame + 1e-9)
