"""What a training run holds: :class:`OnlineRun` (built by ``online.build_run``, saved by its
checkpoint, passed to the algorithm's update and to the evaluation)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from torchrl.checkpoint import RunCheckpointer, StopOnSignal
from torchrl.data import ReplayBuffer
from torchrl.envs import EnvBase

from boots_trl.agents.sac import SACAgent
from boots_trl.training.config import SacBootsConfig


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
    state: dict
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
        done (``state["updates_<schedule>"]``, saved with the checkpoint, advanced by
        :meth:`count`), so updates skipped by an interrupt are made up after a resume, and a
        resumed run makes the same number as an unbroken one."""
        key = f"updates_{schedule}"
        if key not in self.state:  # a fresh run, or a checkpoint saved before the counters
            self.state[key] = updates_owed(self.state["frames"] - frames, self.cfg, per_frame)
        return updates_owed(self.state["frames"], self.cfg, per_frame) - self.state[key]

    def updates(self, schedule: str, frames: int, per_frame: float) -> Iterator[None]:
        """Yield once per update ``schedule`` owes (:meth:`due`); after each finished update,
        count it (``state["updates"]`` and the schedule's counter). A stop request ends the
        loop before the next update: a resume makes up the rest, since what was done is
        counted, not what was due."""
        for _ in range(self.due(schedule, frames, per_frame)):
            if self.stopping:
                return
            yield
            self.state["updates"] += 1
            self.count(schedule)

    def count(self, schedule: str, updates: int = 1) -> None:
        """Record ``updates`` done on ``schedule``."""
        self.state[f"updates_{schedule}"] += updates


def updates_owed(frames: int, cfg: SacBootsConfig, per_frame: float) -> int:
    """Updates a schedule of ``per_frame`` updates per frame owes after ``frames`` frames."""
    return math.floor(max(0, frames - cfg.init_random_frames) * per_frame + 1e-9)
