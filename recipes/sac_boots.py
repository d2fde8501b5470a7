"""SAC and BOOTS-SAC on MuJoCo (`sec:benchmark`, `alg:boots`).

Trains SAC (TorchRL ``SACLoss``, twin Q, auto alpha, UTD 1 after uniform-random warm-up) with a
``Collector`` and a replay buffer. Every ``eval.interval`` env steps it evaluates the
deterministic policy (tanh of the mean), the stochastic policy and BOOTS-SAC: the planner of
`alg:boots` (CEM in the policy's noise space, twin-Q min at the leaves) on a ``DeltaMLPDynamics``
model fit on the replay buffer just before the evaluation (step 3 of `alg:boots`), with the
known reward / termination functions; optionally also with the oracle dynamics.

    python recipes/sac_boots.py preset=halfcheetah seed=0
    python recipes/sac_boots.py preset=hopper eval.oracle=true run_dir=outputs/hopper_s0
    python recipes/sac_boots.py preset=halfcheetah run_dir=outputs/hc_s0 resume=true

Checkpoints (``run_dir/checkpoints``, ``torchrl.checkpoint``) hold the SAC loss module (actor,
critics, targets, log alpha), optimisers, replay buffer, dynamics model + normalisers + its
optimiser, the global RNG state and the step counters. ``resume=true`` continues from the
newest one; the interrupted episode restarts from a reset (env state is not saved).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import torch
from torchrl.checkpoint import Checkpoint, GlobalRNGState, RunCheckpointer
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.envs import ExplorationType, set_exploration_type
from torchrl.record.loggers import TensorboardLogger
from tqdm import tqdm

from boots_trl import keys
from boots_trl.agents.sac import SACAgent, SACConfig, make_sac
from boots_trl.config import apply_overrides, config_to_dict, config_to_hparams
from boots_trl.envs import (
    MUJOCO_ENV_NAMES,
    OracleDynamics,
    make_mujoco_env,
    position_indices,
    reward_fn,
    termination_fn,
)
from boots_trl.models import DeltaMLPDynamics, DynamicsConfig, fit_dynamics_model
from boots_trl.planners import BootsPlanner, CEMConfig


@dataclass(frozen=True)
class EvalConfig:
    """Evaluation schedule and the BOOTS planner (the authors' CEM: 500 x 5, 50 elites, k 4)."""

    interval: int = 10_000  # env steps between evaluations
    episodes: int = 5  # per policy (deterministic, stochastic)
    max_steps: int = 1000  # episode cap
    boots: bool = True
    boots_episodes: int = 1  # planning costs ~0.1 s per action on 2 cores (docs/planner.md)
    oracle: bool = False  # also BOOTS with the true dynamics (OracleDynamics)
    horizon: int = 4
    num_candidates: int = 500
    num_iterations: int = 5
    num_elites: int = 50


@dataclass(frozen=True)
class SacBootsConfig:
    """Recipe defaults; ``preset=`` (recipes/configs/sac_presets.py) applies before overrides."""

    preset: str = "halfcheetah"
    env: str = "HalfCheetah"
    seed: int = 0
    max_episode_steps: int = 1000  # training episodes (gymnasium TimeLimit, truncation)
    total_frames: int = 100_000
    init_random_frames: int = 5_000  # uniform-random actions, no updates before
    frames_per_batch: int = 50  # collector batch; UTD 1 = frames_per_batch updates per batch
    updates_per_frame: float = 1.0
    buffer_size: int = 1_000_000
    sac: SACConfig = field(default_factory=SACConfig)
    model: DynamicsConfig = field(default_factory=DynamicsConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    checkpoint_interval: int = 10_000  # env steps between checkpoints (and one at the end)
    # actor and critics ignore absolute positions (gymnasium's default observation has none;
    # the x kept for the reward would otherwise be an unbounded, irrelevant input)
    position_blind_agent: bool = True
    run_dir: str = "outputs/sac_boots"  # checkpoints/ and tb/ go below
    exp_name: str = "sac_boots"
    resume: bool = False
    threads: int = 1


def _presets() -> dict[str, list[str]]:
    path = Path(__file__).resolve().parent / "configs" / "sac_presets.py"
    spec = importlib.util.spec_from_file_location("sac_presets", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.PRESETS


def resolve_config(argv: list[str]) -> SacBootsConfig:
    """Apply the ``preset=`` overrides first, then the command line's."""
    presets = _presets()
    base = apply_overrides(SacBootsConfig(), [a for a in argv if a.startswith("preset=")])
    if base.preset not in presets:
        raise ValueError(f"preset must be one of {sorted(presets)}, got {base.preset!r}")
    return validate(apply_overrides(base, presets[base.preset] + list(argv)))


def validate(cfg: SacBootsConfig) -> SacBootsConfig:
    """Reject bad settings early, naming the key."""
    name = cfg.env.removesuffix("-v5")
    if name not in MUJOCO_ENV_NAMES:
        raise ValueError(f"env must be one of {list(MUJOCO_ENV_NAMES)}, got {cfg.env!r}")
    for key in ("total_frames", "frames_per_batch", "buffer_size", "checkpoint_interval"):
        if getattr(cfg, key) < 1:
            raise ValueError(f"{key} must be >= 1, got {getattr(cfg, key)}")
    if cfg.eval.interval < 1 or cfg.eval.episodes < 0 or cfg.eval.max_steps < 1:
        raise ValueError(f"bad eval settings: {cfg.eval}")
    if cfg.updates_per_frame <= 0:
        raise ValueError(f"updates_per_frame must be > 0, got {cfg.updates_per_frame}")
    cfg.sac.validate()
    return cfg


def evaluate(env, policy, episodes: int, max_steps: int, exploration: ExplorationType):
    """Mean undiscounted return over completed (or capped) episodes, and the steps taken."""
    returns, steps = [], 0
    with torch.no_grad(), set_exploration_type(exploration):
        for _ in range(episodes):
            if hasattr(policy, "reset"):
                policy.reset()
            rollout = env.rollout(max_steps, policy, break_when_any_done=True)
            returns.append(float(rollout[keys.NEXT, keys.REWARD].sum()))
            steps += rollout.numel()
    return sum(returns) / max(len(returns), 1), steps


def make_planner(cfg: SacBootsConfig, env, agent: SACAgent, dynamics) -> BootsPlanner:
    """BOOTS-SAC: CEM over the policy's noise, ``min(Q1, Q2)`` at the leaves (`equ:boots-q`)."""
    name = cfg.env.removesuffix("-v5")
    done = termination_fn(name)
    return BootsPlanner.from_env(
        env,
        dynamics,
        reward_fn(name),
        agent.qvalues,
        policy=agent.actor,
        done=lambda obs, action, next_obs: done(next_obs),
        horizon=cfg.eval.horizon,
        gamma=cfg.sac.gamma,
        method="cem_noise",
        cem=CEMConfig(
            num_candidates=cfg.eval.num_candidates,
            num_iterations=cfg.eval.num_iterations,
            num_elites=cfg.eval.num_elites,
        ),
        seed=cfg.seed,
    )


def main(cfg: SacBootsConfig) -> dict:
    """Train SAC, evaluate SAC and BOOTS-SAC periodically; return the summary."""
    cfg = validate(cfg)
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    name = cfg.env.removesuffix("-v5")
    run_dir = Path(cfg.run_dir)
    env = make_mujoco_env(name, sim_state=False, max_episode_steps=cfg.max_episode_steps)
    eval_env = make_mujoco_env(name, sim_state=False, max_episode_steps=cfg.eval.max_steps)
    sac_cfg = cfg.sac
    if cfg.position_blind_agent:
        sac_cfg = dataclasses.replace(sac_cfg, ignored_observation_indices=position_indices(name))
    agent = make_sac(env, sac_cfg)
    obs_dim = int(env.observation_spec[keys.OBSERVATION].shape[-1])
    act_dim = int(env.full_action_spec[keys.ACTION].shape[-1])
    model = DeltaMLPDynamics(obs_dim, act_dim, cfg.model.cells)
    model_optimizer = torch.optim.Adam(
        model.parameters(), lr=cfg.model.lr, weight_decay=cfg.model.weight_decay
    )
    buffer = ReplayBuffer(storage=LazyTensorStorage(cfg.buffer_size), batch_size=cfg.sac.batch_size)
    state = {"frames": 0, "updates": 0, "evals": 0, "episodes": 0}
    checkpoint = Checkpoint(
        loss=agent.loss,
        model=model,
        model_optimizer=model_optimizer,
        replay_buffer=buffer,
        rng=GlobalRNGState(),
        run_state=state,
        **{f"optimizer_{k}": opt for k, opt in agent.optimizers.items()},
    )
    checkpoints = run_dir / "checkpoints"
    runner = RunCheckpointer(
        checkpoint,
        directory=checkpoints,
        interval=cfg.checkpoint_interval,
        resume_path=checkpoints if cfg.resume else None,
    )
    resumed = runner.restore()
    start_frames = state["frames"]
    logger = TensorboardLogger(exp_name=cfg.exp_name, log_dir=str(run_dir / "tb"))
    if not resumed:
        logger.log_hparams(config_to_hparams(cfg))
    env.set_seed(cfg.seed + start_frames)
    eval_env.set_seed(cfg.seed + 10_000)
    oracle = OracleDynamics(name, sim_state_key=None) if cfg.eval.oracle else None

    remaining = cfg.total_frames - start_frames
    history: list[dict] = []
    loss_log: dict[str, list[float]] = {"qvalue": [], "actor": [], "alpha": []}
    start = time.perf_counter()
    if remaining <= 0:
        return {"frames": start_frames, "updates": state["updates"], "history": history}
    collector = Collector(
        env,
        agent.actor,
        frames_per_batch=cfg.frames_per_batch,
        total_frames=remaining,
        init_random_frames=max(0, cfg.init_random_frames - start_frames),
        exploration_type=ExplorationType.RANDOM,
        auto_register_policy_transforms=False,
    )
    update_credit = 0.0
    bar = tqdm(total=cfg.total_frames, initial=start_frames, desc="env steps", mininterval=2.0)
    try:
        for data in collector:
            data = data.reshape(-1).exclude("loc", "scale")
            buffer.extend(data)
            state["frames"] += data.numel()
            frames = state["frames"]
            bar.update(data.numel())
            done = data[keys.NEXT, keys.DONE].squeeze(-1)
            if done.any():
                episode_return = data[keys.NEXT, "episode_reward"][done].mean()
                state["episodes"] += int(done.sum())
                logger.log_scalar("train/return", float(episode_return), frames)
            if frames > cfg.init_random_frames:
                update_credit += data.numel() * cfg.updates_per_frame
                losses = None
                while update_credit >= 1.0:
                    losses = agent.update(buffer.sample())
                    update_credit -= 1.0
                    state["updates"] += 1
                if losses is not None:
                    for key in loss_log:
                        loss_log[key].append(float(losses[f"loss_{key}"]))
                        logger.log_scalar(f"loss/{key}", loss_log[key][-1], frames)
                    logger.log_scalar("train/alpha", float(losses["alpha"]), frames)
                    bar.set_postfix_str(f"q {loss_log['qvalue'][-1]:.3g}", refresh=False)
            if frames // cfg.eval.interval > state["evals"]:
                state["evals"] = frames // cfg.eval.interval
                history.append(
                    run_evaluation(
                        cfg, eval_env, agent, model, model_optimizer, buffer, oracle, logger, frames
                    )
                )
            runner.save(frames)
    finally:
        collector.shutdown()
        bar.close()
    runner.save(state["frames"], force=True)
    seconds = time.perf_counter() - start
    logger.experiment.flush()
    return {
        "frames": state["frames"],
        "start_frames": start_frames,
        "updates": state["updates"],
        "history": history,
        "losses": loss_log,
        "finite_losses": all(math.isfinite(v) for vs in loss_log.values() for v in vs),
        "seconds": seconds,
        "steps_per_second": (state["frames"] - start_frames) / seconds,
        "config": config_to_dict(cfg),
        "resumed": resumed,
        "replay_size": len(buffer),
    }


def run_evaluation(cfg, eval_env, agent, model, model_optimizer, buffer, oracle, logger, step):
    """Deterministic / stochastic SAC and BOOTS-SAC (learned model, optionally oracle)."""
    row: dict = {"frames": step}
    row["policy_return"], _ = evaluate(
        eval_env, agent.actor, cfg.eval.episodes, cfg.eval.max_steps, ExplorationType.DETERMINISTIC
    )
    row["stochastic_return"], _ = evaluate(
        eval_env, agent.actor, cfg.eval.episodes, cfg.eval.max_steps, ExplorationType.RANDOM
    )
    logger.log_scalar("eval/policy_return", row["policy_return"], step)
    logger.log_scalar("eval/stochastic_return", row["stochastic_return"], step)
    if cfg.eval.boots:
        fit = fit_dynamics_model(
            model,
            buffer,
            cfg.model.steps_per_fit,
            cfg.model.batch_size,
            optimizer=model_optimizer,
            validation_fraction=cfg.model.validation_fraction,
            grad_clip=cfg.model.grad_clip,
        )
        row.update(model_train_mse=fit["train_mse"], model_val_mse=fit["val_mse"])
        logger.log_scalar("model/val_mse", fit["val_mse"], step)
        logger.log_scalar("model/train_mse", fit["train_mse"], step)
        variants = [("boots", model)]
        if oracle is not None:
            variants.append(("boots_oracle", lambda obs, action: oracle(obs, action)[0]))
        for label, dynamics in variants:
            planner = make_planner(cfg, eval_env, agent, dynamics)
            tic = time.perf_counter()
            row[f"{label}_return"], steps = evaluate(
                eval_env,
                planner,
                cfg.eval.boots_episodes,
                cfg.eval.max_steps,
                ExplorationType.RANDOM,
            )
            ms = 1e3 * (time.perf_counter() - tic) / max(steps, 1)
            logger.log_scalar(f"eval/{label}_return", row[f"{label}_return"], step)
            suffix = "" if label == "boots" else "_oracle"
            logger.log_scalar(f"planner/ms_per_action{suffix}", ms, step)
            row[f"{label}_ms_per_action"] = ms
    tqdm.write(f"[eval @ {step}] " + ", ".join(f"{k}={v:.4g}" for k, v in row.items()))
    return row


if __name__ == "__main__":
    main(resolve_config(sys.argv[1:]))
