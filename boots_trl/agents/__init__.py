"""Agent factories built from TorchRL parts (actor, loss, target updater, optimiser)."""

from __future__ import annotations

from boots_trl.agents.dqn import DQNAgent, DQNConfig, make_dqn, toy_epsilon

__all__ = ["DQNAgent", "DQNConfig", "make_dqn", "toy_epsilon"]
