"""The paper's environments, imported as ``boots_trl.envs``."""

from __future__ import annotations

from boots_trl.envs.piecewise_env import PiecewiseLinearMDPEnv
from boots_trl.envs.piecewise_mdp import (
    PiecewiseLinearMDP,
    expressivity_mdp,
    lipschitz_expressivity_mdp,
    paper_semi_rand_mdp,
    rand_mdp,
    semi_rand_mdp,
)

__all__ = [
    "PiecewiseLinearMDP",
    "PiecewiseLinearMDPEnv",
    "expressivity_mdp",
    "lipschitz_expressivity_mdp",
    "paper_semi_rand_mdp",
    "rand_mdp",
    "semi_rand_mdp",
]
