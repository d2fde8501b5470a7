"""Agent factories built from TorchRL parts (actor, loss, target updater, optimiser)."""

from __future__ import annotations

from boots_trl.agents.categorical import GreedyPolicy, make_categorical_actor
from boots_trl.agents.dqn import DQNAgent, DQNConfig, make_dqn, toy_epsilon
from boots_trl.agents.mbpo import MBPOAgent, MBPOConfig, make_mbpo, mbpo_iteration
from boots_trl.agents.mbsac import MBSACConfig, imagine, mbsac_batch, mbsac_update
from boots_trl.agents.sac import SACAgent, SACConfig, make_sac
from boots_trl.agents.slbo import SLBOAgent, SLBOConfig, make_slbo, slbo_iteration

__all__ = [
    "DQNAgent",
    "DQNConfig",
    "GreedyPolicy",
    "imagine",
    "MBPOAgent",
    "MBPOConfig",
    "MBSACConfig",
    "SACAgent",
    "SACConfig",
    "SLBOAgent",
    "SLBOConfig",
    "make_categorical_actor",
    "make_dqn",
    "make_mbpo",
    "make_sac",
    "make_slbo",
    "mbsac_batch",
    "mbsac_update",
    "mbpo_iteration",
    "slbo_iteration",
    "toy_epsilon",
]
