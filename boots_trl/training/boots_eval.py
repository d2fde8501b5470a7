"""Evaluation of a MuJoCo run: the deterministic / stochastic policy and BOOTS (`alg:boots`).

BOOTS-SAC / BOOTS-MBSAC: the planner of `alg:boots` (CEM in the policy's noise space,
``min(Q1, Q2)`` at the leaves) through the run's learned model (refit ``model.steps_per_fit``
steps on the replay buffer first, step 3 of `alg:boots`) and, optionally, the oracle.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import torch
from torchrl.envs import EnvBase, ExplorationType
from tqdm import tqdm

from boots_trl.models import fit_with_config
from boots_trl.planners import BootsPlanner
from boots_trl.stats import relative_gain
from boots_trl.training.paired import (
    Variant,
    mean_return,
    ms_per_action,
    paired_episodes,
    start_seeds,
)

if TYPE_CHECKING:
    from boots_trl.agents.sac import SACAgent
    from boots_trl.training.config import EvalConfig
    from boots_trl.training.records import EpisodeRecord
    from boots_trl.training.run import OnlineRun

FINAL_PREFIX = "final/"  # the hparams dashboard's metrics: the last evaluation, written once


# TensorBoard's CUSTOM SCALARS page: one chart per quantity with every variant in it (the
# same layout in every run, so TensorBoard shows each chart once; a tag a run does not write
# is simply absent from it). Tags are regular expressions, anchored here.
RETURNS_LAYOUT = {
    "evaluation": {
        "return: policy, BOOTS (model), BOOTS (oracle)": [
            "Multiline",
            ["^eval/policy_return$", "^eval/boots_return$", "^eval/boots_oracle_return$"],
        ],
        "BOOTS gain over the policy (fraction: 0.1 = +10%)": [
            "Multiline",
            ["^eval/boots_gain$", "^eval/boots_oracle_gain$"],
        ],
        "return: training episodes, stochastic and deterministic policy": [
            "Multiline",
            ["^train/return$", "^eval/stochastic_return$", "^eval/policy_return$"],
        ],
    }
}


def final_metrics(eval_cfg: EvalConfig) -> tuple[str, ...]:
    """The ``final/*`` tags a run with ``eval_cfg`` writes (what its hparams declare)."""
    names = ["policy_return", "stochastic_return"]
    if eval_cfg.boots:
        names += ["boots_return", "boots_gain"]
        if eval_cfg.oracle:
            names += ["boots_oracle_return", "boots_oracle_gain"]
    return tuple(FINAL_PREFIX + name for name in names)


def log_final_metrics(logger, eval_cfg: EvalConfig, evaluation: dict) -> None:
    """``final/*``: ``evaluation``'s values of :func:`final_metrics`, once, at its step (the
    hparams dashboard reads them; ``eval/*`` holds the time series)."""
    for tag in final_metrics(eval_cfg):
        logger.log_scalar(tag, evaluation[tag.removeprefix(FINAL_PREFIX)], evaluation["frames"])


def make_boots_planner(
    env_name: str,
    env: EnvBase,
    agent: SACAgent,
    dynamics: Callable,
    eval_cfg: EvalConfig,
    gamma: float,
    seed: int,
) -> BootsPlanner:
    """BOOTS over a SAC agent with ``eval_cfg.planner``: CEM over the policy's noise (or over
    actions), ``min(Q1, Q2)`` at the leaves (`equ:boots-q`).

    With an ensemble model, ``eval_cfg.ensemble_planning`` picks how its members enter
    (:func:`ensemble_planning`)."""
    from boots_trl.envs import reward_fn, termination_fn

    done = termination_fn(env_name)
    dynamics, members = ensemble_planning(dynamics, eval_cfg.ensemble_planning)
    # a torch model compiles; the MuJoCo oracle (numpy) would only graph-break
    compiled = eval_cfg.planner.compile and isinstance(dynamics, torch.nn.Module)
    return BootsPlanner.from_env(
        env,
        dynamics,
        reward_fn(env_name),
        agent.qvalues,
        policy=agent.actor,
        done=lambda obs, action, next_obs: done(next_obs),
        gamma=gamma,
        config=eval_cfg.planner,
        seed=seed,
        compile=compiled,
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
    """Deterministic / stochastic policy and BOOTS (learned model, optionally the oracle), all
    from the run's evaluation start states (:func:`~boots_trl.training.paired.start_seeds`):
    BOOTS plays the first ``eval.boots_episodes`` of them, so its gain is paired."""
    from boots_trl.envs import episode_breakdown

    cfg, env = run.cfg, run.eval_env
    seeds = start_seeds(cfg.seed, cfg.eval.episodes)
    episodes = paired_episodes(
        env,
        {
            "policy": Variant(run.agent.actor, ExplorationType.DETERMINISTIC),
            "stochastic": Variant(run.agent.actor, ExplorationType.RANDOM),
        },
        seeds,
        cfg.eval.max_steps,
        breakdown=episode_breakdown(run.env_name),
    )
    row: dict = {"frames": step}
    for label, records in episodes.items():
        row[f"{label}_return"] = mean_return(records)
        logger.log_scalar(f"eval/{label}_return", row[f"{label}_return"], step)
    lengths = [r.length for r in episodes["policy"]]
    logger.log_scalar("eval/episode_length", sum(lengths) / len(lengths), step)
    if cfg.eval.boots:
        episodes.update(_evaluate_boots(run, oracle, logger, step, row, episodes["policy"]))
    row["episodes"] = {label: [r.to_dict() for r in records] for label, records in episodes.items()}
    tqdm.write(
        f"[eval @ {step}] "
        + ", ".join(f"{k}={v:.4g}" for k, v in row.items() if isinstance(v, (int, float)))
    )
    return row


def _evaluate_boots(
    run: OnlineRun, oracle, logger, step: int, row: dict, policy_episodes: list[EpisodeRecord]
) -> dict[str, list[EpisodeRecord]]:
    from boots_trl.envs import episode_breakdown

    cfg = run.cfg
    fit = fit_with_config(
        run.model, run.buffer, cfg.model.steps_per_fit, cfg.model, run.model_optimizer
    )
    row["model_val_mse"] = fit["val_mse"]
    if cfg.model.steps_per_fit:  # no steps (the model the training loop fit): no train loss
        row["model_train_loss"] = fit["train_loss"]
    run.log_model_fit(fit, step)
    variants = {"boots": run.model}
    if oracle is not None:
        variants["boots_oracle"] = oracle_next_observation(oracle)
    planners = {
        label: Variant(
            make_boots_planner(
                run.env_name, run.eval_env, run.agent, dynamics, cfg.eval, cfg.sac.gamma, cfg.seed
            ),
            ExplorationType.RANDOM,
        )
        for label, dynamics in variants.items()
    }
    paired = policy_episodes[: cfg.eval.boots_episodes]  # the same starts as the policy's first
    seeds = [e.start_seed for e in paired]
    episodes = paired_episodes(
        run.eval_env, planners, seeds, cfg.eval.max_steps, breakdown=episode_breakdown(run.env_name)
    )
    policy_return = mean_return(paired)
    for label, records in episodes.items():
        row[f"{label}_return"] = mean_return(records)
        ms = ms_per_action(records)
        row[f"{label}_ms_per_action"] = ms
        logger.log_scalar(f"eval/{label}_return", row[f"{label}_return"], step)
        suffix = "" if label == "boots" else "_oracle"
        logger.log_scalar(f"planner/ms_per_action{suffix}", ms, step)
    for label in episodes:  # fractions: 0.1 = +10%
        row[f"{label}_gain"] = relative_gain(row[f"{label}_return"], policy_return)
        logger.log_scalar(f"eval/{label}_gain", row[f"{label}_gain"], step)
    return episodes
