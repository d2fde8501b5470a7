"""What a training run holds: :class:`OnlineRun` (built by ``online.build_run``, saved by its
checkpoint, passed to the algorithm's update and to the evaluation)."""

from __future__ import annotations

from dataclasses import dataclass, field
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
    # fractional update counts carried between collected batches, per schedule
    credit: dict[str, float] = field(default_factory=dict)
    recipe: str = ""  # set by load_run: the algorithm that trained it
    stop: StopOnSignal | None = None  # set while training: SIGINT / SIGTERM received
    logger: Any = None  # the trainer's TensorboardLogger, for what an update logs itself

    @property
    def stopping(self) -> bool:
        """Whether a stop was requested (update loops end early, the trainer checkpoints)."""
        return self.stop is not None and self.stop.requested

    @property
    def env_name(self) -> str:
        """The MuJoCo task without its version suffix."""
        return self.cfg.env.removesuffix("-v5")

    def due(self, schedule: str, frames: int, per_frame: float) -> int:
        """Whole updates ``schedule`` owes for ``frames`` new frames at ``per_frame``."""
        owed = self.credit.get(schedule, 0.0) + frames * per_frame
        self.credit[schedule] = owed - int(owed)
        return int(owed)
