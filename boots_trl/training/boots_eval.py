"""Evaluation of a MuJoCo run: the deterministic / stochastic policy and BOOTS (`alg:boots`).

BOOTS-SAC / BOOTS-MBSAC: the planner of `alg:boots` (CEM in the policy's noise space,
``min(Q1, Q2)`` at the leaves) through the run's learned model (refit ``model.steps_per_fit``
steps on the replay buffer first, step 3 of `alg:boots`) and, optionally, the oracle.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import torch
from torchrl.envs import EnvBase, ExplorationType, set_exploration_type
from tqdm import tqdm

from boots_trl import keys
from boots_trl.models import fit_with_config
from boots_trl.planners import BootsPlanner

if TYPE_CHECKING:
    from boots_trl.agents.sac import SACAgent
    from boots_trl.training.config import EvalConfig
    from boots_trl.training.run import OnlineRun

# scalar tags the hparams dashboard relates the config to (the latest evaluation's values)
FINAL_METRICS = (
    "final/policy_return",
    "final/stochastic_return",
    "final/boots_return",
    "final/boots_gain",
    "final/boots_oracle_return",
)


def evaluate_episodes(
    env: EnvBase, policy: Callable, episodes: int, max_steps: int, exploration: ExplorationType
) -> dict[str, float]:
    """Mean undiscounted return and length over ``episodes`` (capped) episodes, steps taken."""
    returns, lengths = [], []
    with torch.no_grad(), set_exploration_type(exploration):
        for _ in range(episodes):
            if hasattr(policy, "reset"):
                policy.reset()
            rollout = env.rollout(max_steps, policy, break_when_any_done=True)
            returns.append(float(rollout[keys.NEXT, keys.REWARD].sum()))
            lengths.append(rollout.numel())
    count = max(len(returns), 1)
    return {"return": sum(returns) / count, "length": sum(lengths) / count, "steps": sum(lengths)}


def relative_gain(boots_return: float, policy_return: float) -> float:
    """Relative gain of BOOTS over its policy (`fig:oracle-planning-gain`)."""
    return (boots_return - policy_return) / max(abs(policy_return), 1e-8)


def make_boots_planner(
    env_name: str,
    env: EnvBase,
    agent: SACAgent,
    dynamics: Callable,
    eval_cfg: EvalConfig,
    gamma: float,
    seed: int,
) -> BootsPlanner:
    """BOOTS over a SAC agent: CEM over the policy's noise (``eval_cfg.method``: or over
    actions), ``min(Q1, Q2)`` at the leaves (`equ:boots-q`).

    With an ensemble model, ``eval_cfg.ensemble_planning`` picks how its members enter
    (:func:`ensemble_planning`)."""
    from boots_trl.envs import reward_fn, termination_fn

    done = termination_fn(env_name)
    dynamics, members = ensemble_planning(dynamics, eval_cfg.ensemble_planning)
    return BootsPlanner.from_env(
        env,
        dynamics,
        reward_fn(env_name),
        agent.qvalues,
        policy=agent.actor,
        done=lambda obs, action, next_obs: done(next_obs),
        horizon=eval_cfg.horizon,
        gamma=gamma,
        method=eval_cfg.method,
        objective=eval_cfg.objective,
        cem=eval_cfg.cem(),
        seed=seed,
        autocast=eval_cfg.autocast or None,
        # a torch model compiles; the MuJoCo oracle (numpy) would only graph-break
        compile=eval_cfg.compile and isinstance(dynamics, torch.nn.Module),
        **members,
    )


def ensemble_planning(dynamics: Callable, mode: str) -> tuple[Callable, dict]:
    """``(planner dynamics, planner member kwargs)`` for ``eval.ensemble_planning``.

    ``"mean"``: the model as it predicts (an ensemble: its elites' mean); ``"trajectory"``:
    each candidate through one elite (row-wise elites, PETS's TS-inf); ``"min"`` / ``"lcb"``:
    each candidate through every elite, scored by the worst / ``mean - std`` return. Other
    dynamics (a single model, the oracle) have one member and are planned with as they are
    (the config check refuses a non-"mean" mode without ``model.kind=ensemble``).
    """
    from boots_trl.models import EnsemblePredictionView, GaussianEnsembleDynamics

    if mode == "mean" or not isinstance(dynamics, GaussianEnsembleDynamics):
        return dynamics, {}
    view = EnsemblePredictionView(dynamics, "trajectory")
    if mode == "trajectory":
        return view, {}
    return view, {"model_members": dynamics.num_elites, "member_reduction": mode}


def oracle_next_observation(oracle: Callable) -> Callable:
    """``(obs, action) -> next_obs`` of an ``OracleDynamics`` (drops its sim state)."""
    return lambda obs, action: oracle(obs, action)[0]


def run_evaluation(run: OnlineRun, oracle, logger, step: int) -> dict:
    """Deterministic / stochastic policy and BOOTS (learned model, optionally the oracle)."""
    cfg, env = run.cfg, run.eval_env
    row: dict = {"frames": step}
    for label, exploration in (
        ("policy", ExplorationType.DETERMINISTIC),
        ("stochastic", ExplorationType.RANDOM),
    ):
        result = evaluate_episodes(
            env, run.agent.actor, cfg.eval.episodes, cfg.eval.max_steps, exploration
        )
        row[f"{label}_return"] = result["return"]
        logger.log_scalar(f"eval/{label}_return", result["return"], step)
        logger.log_scalar(f"final/{label}_return", result["return"], step)
        if label == "policy":
            logger.log_scalar("eval/episode_length", result["length"], step)
    if cfg.eval.boots:
        _evaluate_boots(run, oracle, logger, step, row)
    tqdm.write(f"[eval @ {step}] " + ", ".join(f"{k}={v:.4g}" for k, v in row.items()))
    return row


def _evaluate_boots(run: OnlineRun, oracle, logger, step: int, row: dict) -> None:
    cfg = run.cfg
    fit = fit_with_config(
        run.model, run.buffer, cfg.model.steps_per_fit, cfg.model, run.model_optimizer
    )
    row.update(model_train_loss=fit["train_loss"], model_val_mse=fit["val_mse"])
    logger.log_scalar("model/val_mse", fit["val_mse"], step)
    if cfg.model.steps_per_fit:
        logger.log_scalar("model/train_loss", fit["train_loss"], step)
    variants = [("boots", run.model)]
    if oracle is not None:
        variants.append(("boots_oracle", oracle_next_observation(oracle)))
    for label, dynamics in variants:
        planner = make_boots_planner(
            run.env_name, run.eval_env, run.agent, dynamics, cfg.eval, cfg.sac.gamma, cfg.seed
        )
        tic = time.perf_counter()
        result = evaluate_episodes(
            run.eval_env,
            planner,
            cfg.eval.boots_episodes,
            cfg.eval.max_steps,
            ExplorationType.RANDOM,
        )
        ms = 1e3 * (time.perf_counter() - tic) / max(result["steps"], 1)
        row[f"{label}_return"] = result["return"]
        row[f"{label}_ms_per_action"] = ms
        logger.log_scalar(f"eval/{label}_return", result["return"], step)
        logger.log_scalar(f"final/{label}_return", result["return"], step)
        suffix = "" if label == "boots" else "_oracle"
        logger.log_scalar(f"planner/ms_per_action{suffix}", ms, step)
    gain = relative_gain(row["boots_return"], row["policy_return"])
    row["boots_gain"] = gain
    logger.log_scalar("final/boots_gain", gain, step)
