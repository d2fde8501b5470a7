"""Agent factories built from TorchRL parts (actor, loss, target updater, optimiser).

Two MBPOs, named for where they run: the toy experiments' (``make_toy_mbpo``: discrete SAC
on imagined rollouts of the 1-D MDP, `app:implement_toy`) and the MuJoCo one (``branched``:
Janner et al.'s branched rollouts and mixed batches, run by ``recipes/mbpo_boots.py``)."""

from __future__ import annotations

from boots_trl.lazy import lazy_exports

_EXPORTS = {
    "DQNAgent": "dqn",
    "DQNConfig": "dqn",
    "GreedyPolicy": "categorical",
    "imagine": "mbsac",
    "make_categorical_actor": "categorical",
    "make_dqn": "dqn",
    "make_toy_mbpo": "toy_mbpo",
    "make_sac": "sac",
    "make_slbo": "slbo",
    "toy_mbpo_iteration": "toy_mbpo",
    "ToyMBPOAgent": "toy_mbpo",
    "ToyMBPOConfig": "toy_mbpo",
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
