"""Agent factories built from TorchRL parts (actor, loss, target updater, optimiser)."""

from __future__ import annotations

from boots_trl.lazy import lazy_exports

_EXPORTS = {
    "DQNAgent": "dqn",
    "DQNConfig": "dqn",
    "GreedyPolicy": "categorical",
    "imagine": "mbsac",
    "make_categorical_actor": "categorical",
    "make_dqn": "dqn",
    "make_mbpo": "mbpo",
    "make_sac": "sac",
    "make_slbo": "slbo",
    "mbpo_iteration": "mbpo",
    "MBPOAgent": "mbpo",
    "MBPOConfig": "mbpo",
    "mbsac_batch": "mbsac",
    "mbsac_update": "mbsac",
    "MBSACConfig": "config",
    "SACAgent": "sac",
    "SACConfig": "config",
    "slbo_iteration": "slbo",
    "SLBOAgent": "slbo",
    "SLBOConfig": "slbo",
    "toy_epsilon": "dqn",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = sorted(_EXPORTS)
