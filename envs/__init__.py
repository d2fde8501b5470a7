"""The paper's environments, imported as ``boots_trl.envs``."""

from __future__ import annotations

from boots_trl.envs.model_env import LearnedModelEnv
from boots_trl.envs.piecewise_env import PiecewiseLinearMDPEnv
from boots_trl.envs.piecewise_mdp import (
    PiecewiseLinearMDP,
    expressivity_mdp,
    lipschitz_expressivity_mdp,
    paper_semi_rand_mdp,
    rand_mdp,
    semi_rand_mdp,
)

# MuJoCo names load lazily (gymnasium + mujoco on first use), see envs/mujoco_envs.py.
_MUJOCO_NAMES = (
    "LAYOUTS",
    "MUJOCO_ENV_NAMES",
    "SIM_STATE",
    "MujocoLayout",
    "OracleDynamics",
    "make_mujoco_env",
    "make_planning_gym_env",
    "group_indices",
    "position_indices",
    "reward_fn",
    "termination_fn",
)


def __getattr__(name: str):
    if name in _MUJOCO_NAMES:
        from boots_trl.envs import mujoco_envs

        return getattr(mujoco_envs, name)
    raise AttributeError(f"module 'boots_trl.envs' has no attribute {name!r}")


__all__ = [
    *_MUJOCO_NAMES,
    "LearnedModelEnv",
    "PiecewiseLinearMDP",
    "PiecewiseLinearMDPEnv",
    "expressivity_mdp",
    "lipschitz_expressivity_mdp",
    "paper_semi_rand_mdp",
    "rand_mdp",
    "semi_rand_mdp",
]
