"""The paper's environments, imported as ``boots_trl.envs``.

Names load their module on first use: the MuJoCo ones import gymnasium + mujoco, the layouts
(``LAYOUTS``, ``group_indices``, ...) nothing heavy."""

from __future__ import annotations

from boots_trl.lazy import lazy_exports

_EXPORTS = {
    "LearnedModelEnv": "model_env",
    "PiecewiseLinearMDPEnv": "piecewise_env",
    "MonteCarloEstimate": "monte_carlo",
    "monte_carlo_return": "monte_carlo",
    **dict.fromkeys(
        (
            "PiecewiseLinearMDP",
            "expressivity_mdp",
            "lipschitz_expressivity_mdp",
            "paper_semi_rand_mdp",
            "rand_mdp",
            "semi_rand_mdp",
        ),
        "piecewise_mdp",
    ),
    **dict.fromkeys(
        ("LAYOUTS", "MUJOCO_ENV_NAMES", "MujocoLayout", "group_indices", "position_indices"),
        "mujoco_layouts",
    ),
    **dict.fromkeys(
        (
            "SIM_STATE",
            "OracleDynamics",
            "make_mujoco_env",
            "make_planning_gym_env",
            "episode_breakdown",
            "reward_fn",
            "reward_terms",
            "termination_fn",
        ),
        "mujoco_envs",
    ),
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = sorted(_EXPORTS)
