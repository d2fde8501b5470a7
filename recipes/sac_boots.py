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
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import torch
from tensordict import TensorDictBase
from torchrl.checkpoint import Checkpoint, GlobalRNGState, RunCheckpointer
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.envs import EnvBase, ExplorationType, set_exploration_type
from torchrl.record.loggers import TensorboardLogger
from tqdm import tqdm

from boots_trl import keys
from boots_trl.agents.sac import SACAgent, SACConfig, make_sac
from boots_trl.config import (
    apply_overrides,
    config_from_dict,
    config_to_dict,
    config_to_hparams,
    import_script,
)
from boots_trl.envs import (
    MUJOCO_ENV_NAMES,
    OracleDynamics,
    make_mujoco_env,
    position_indices,
    reward_fn,
    termination_fn,
)
from boots_trl.models import DynamicsConfig, fit_with_config, make_dynamics_model
from boots_trl.planners import BootsPlanner, CEMConfig
from boots_trl.planners.functional import OBJECTIVES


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
    objective: str = "paper"  # or "authors" (their coded off-by-one variant, docs/planner.md)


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
    device: str = "cpu"  # networks, model, replay and env tensors ("cuda": simulator stays on CPU)


def load_presets(filename: str = "sac_presets.py") -> dict[str, list[str]]:
    """``PRESETS`` of ``recipes/configs/<filename>``."""
    return import_script(Path(__file__).resolve().parent / "configs" / filename).PRESETS


def resolve_config(
    argv: list[str],
    config: SacBootsConfig | None = None,
    presets_file: str = "sac_presets.py",
    check=None,
) -> SacBootsConfig:
    """Apply the ``preset=`` overrides first, then the command line's; validate."""
    presets = load_presets(presets_file)
    base = apply_overrides(config or SacBootsConfig(), [a for a in argv if a.startswith("preset=")])
    if base.preset not in presets:
        raise ValueError(f"preset must be one of {sorted(presets)}, got {base.preset!r}")
    return (check or validate)(apply_overrides(base, presets[base.preset] + list(argv)))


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
    try:
        device = torch.device(cfg.device)
    except RuntimeError:
        raise ValueError(f"device must name a torch device, got {cfg.device!r}") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device={cfg.device!r} but torch.cuda.is_available() is False")
    if cfg.eval.objective not in OBJECTIVES:
        raise ValueError(f"eval.objective must be one of {OBJECTIVES}, got {cfg.eval.objective!r}")
    cfg.sac.validate()
    cfg.model.validate()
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
        objective=cfg.eval.objective,
        cem=CEMConfig(
            num_candidates=cfg.eval.num_candidates,
            num_iterations=cfg.eval.num_iterations,
            num_elites=cfg.eval.num_elites,
        ),
        seed=cfg.seed,
    )


CONFIG_CLASS = SacBootsConfig
CONFIG_FILE = "config.json"  # the resolved config, written into run_dir by every run


@dataclass
class Run:
    """Everything a training run holds (and its checkpoint saves)."""

    cfg: SacBootsConfig
    env: EnvBase
    eval_env: EnvBase
    agent: SACAgent
    model: torch.nn.Module
    model_optimizer: torch.optim.Optimizer
    buffer: ReplayBuffer
    state: dict
    runner: RunCheckpointer
    resumed: bool
    # fractional update counts carried between collected batches, per schedule
    credit: dict[str, float] = field(default_factory=dict)

    def due(self, schedule: str, frames: int, per_frame: float) -> int:
        """Whole updates ``schedule`` owes for ``frames`` new frames at ``per_frame``."""
        owed = self.credit.get(schedule, 0.0) + frames * per_frame
        self.credit[schedule] = owed - int(owed)
        return int(owed)


def build_run(cfg: SacBootsConfig) -> Run:
    """Envs, agent, model, buffer and checkpointer; restores the newest checkpoint on resume."""
    name = cfg.env.removesuffix("-v5")
    run_dir = Path(cfg.run_dir)
    device = torch.device(cfg.device)
    env = make_mujoco_env(
        name, sim_state=False, max_episode_steps=cfg.max_episode_steps, device=device
    )
    eval_env = make_mujoco_env(
        name, sim_state=False, max_episode_steps=cfg.eval.max_steps, device=device
    )
    sac_cfg = cfg.sac
    if cfg.position_blind_agent:
        sac_cfg = dataclasses.replace(sac_cfg, ignored_observation_indices=position_indices(name))
    agent = make_sac(env, sac_cfg)
    obs_dim = int(env.observation_spec[keys.OBSERVATION].shape[-1])
    act_dim = int(env.full_action_spec[keys.ACTION].shape[-1])
    model = make_dynamics_model(cfg.model, obs_dim, act_dim).to(device)
    model_optimizer = torch.optim.Adam(
        model.parameters(), lr=cfg.model.lr, weight_decay=cfg.model.weight_decay
    )
    buffer = ReplayBuffer(storage=LazyTensorStorage(cfg.buffer_size, device=device))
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
    if cfg.resume and not checkpoints.is_dir():
        raise FileNotFoundError(f"resume=true but {checkpoints} does not exist")
    runner = RunCheckpointer(
        checkpoint,
        directory=checkpoints,
        interval=cfg.checkpoint_interval,
        resume_path=checkpoints if cfg.resume else None,
    )
    resumed = bool(runner.restore())
    return Run(cfg, env, eval_env, agent, model, model_optimizer, buffer, state, runner, resumed)


def save_config(cfg: SacBootsConfig, recipe: str) -> None:
    """Write ``run_dir/config.json`` (read back by :func:`load_config`, e.g. by the ablation)."""
    run_dir = Path(cfg.run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    payload = {"recipe": recipe, "config": config_to_dict(cfg)}
    (run_dir / CONFIG_FILE).write_text(json.dumps(payload, indent=1))


def load_run(run_dir: str | Path, recipes: dict[str, tuple], device: str | None = None) -> Run:
    """Rebuild a finished or interrupted run from ``run_dir`` (config.json + newest checkpoint).

    ``recipes`` maps the recipe name stored in config.json to ``(config class, build function)``;
    ``device`` (optional) loads it onto another device than it was trained on.
    """
    path = Path(run_dir) / CONFIG_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: is {run_dir} a sac_boots / mbsac_boots run?")
    payload = json.loads(path.read_text())
    if payload["recipe"] not in recipes:
        raise ValueError(f"{path} names recipe {payload['recipe']!r}; known: {sorted(recipes)}")
    config_class, build = recipes[payload["recipe"]]
    cfg = config_from_dict(config_class, payload["config"])
    cfg = dataclasses.replace(cfg, run_dir=str(run_dir), resume=True)
    if device is not None:
        cfg = dataclasses.replace(cfg, device=device)
    run = build(validate(cfg))
    if not run.resumed:
        raise FileNotFoundError(f"no checkpoint under {Path(run_dir) / 'checkpoints'}")
    return run


def sac_update(run: Run, data) -> TensorDictBase | None:
    """After a collected batch: ``updates_per_frame`` SAC updates on replay samples and
    ``model.updates_per_frame`` dynamics-model steps (the model trained alongside SAC)."""
    cfg = run.cfg
    losses = None
    for _ in range(run.due("sac", data.numel(), cfg.updates_per_frame)):
        losses = run.agent.update(run.buffer.sample(cfg.sac.batch_size))
        run.state["updates"] += 1
    model_steps = run.due("model", data.numel(), cfg.model.updates_per_frame)
    if model_steps:
        fit_with_config(
            run.model, run.buffer, model_steps, cfg.model, run.model_optimizer, validate=False
        )
    return losses


def main(cfg: SacBootsConfig) -> dict:
    """Train SAC, evaluate SAC and BOOTS-SAC periodically; return the summary."""
    cfg = validate(cfg)
    return train(cfg, build_run, sac_update, recipe="sac_boots")


def train(cfg, build, update, *, recipe: str, before_updates=None) -> dict:
    """The shared loop: collect, ``update(run, batch)`` after the warm-up, evaluate, checkpoint.

    ``before_updates(run, logger)`` runs once when the random warm-up ends (MBSAC's model
    pretraining).
    """
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    name = cfg.env.removesuffix("-v5")
    run_dir = Path(cfg.run_dir)
    run = build(cfg)
    env, eval_env, agent, state, runner = run.env, run.eval_env, run.agent, run.state, run.runner
    resumed = run.resumed
    save_config(cfg, recipe)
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
    bar = tqdm(total=cfg.total_frames, initial=start_frames, desc="env steps", mininterval=2.0)
    try:
        for data in collector:
            data = data.reshape(-1).exclude("loc", "scale")
            run.buffer.extend(data)
            state["frames"] += data.numel()
            frames = state["frames"]
            bar.update(data.numel())
            done = data[keys.NEXT, keys.DONE].squeeze(-1)
            if done.any():
                episode_return = data[keys.NEXT, "episode_reward"][done].mean()
                state["episodes"] += int(done.sum())
                logger.log_scalar("train/return", float(episode_return), frames)
            warm = frames >= cfg.init_random_frames
            if warm and before_updates is not None and not state.get("warmed_up", False):
                before_updates(run, logger)  # on the random warm-up data only
                state["warmed_up"] = True
            if frames > cfg.init_random_frames:
                losses = update(run, data)
                if losses is not None:
                    for key in loss_log:
                        loss_log[key].append(float(losses[f"loss_{key}"]))
                        logger.log_scalar(f"loss/{key}", loss_log[key][-1], frames)
                    logger.log_scalar("train/alpha", float(losses["alpha"]), frames)
                    bar.set_postfix_str(f"q {loss_log['qvalue'][-1]:.3g}", refresh=False)
            if frames // cfg.eval.interval > state["evals"]:
                state["evals"] = frames // cfg.eval.interval
                history.append(run_evaluation(run, oracle, logger, frames))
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
        "replay_size": len(run.buffer),
    }


def run_evaluation(run: Run, oracle, logger, step: int) -> dict:
    """Deterministic / stochastic SAC and BOOTS-SAC (learned model, optionally oracle)."""
    cfg, eval_env, agent, model = run.cfg, run.eval_env, run.agent, run.model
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
        fit = fit_with_config(
            model, run.buffer, cfg.model.steps_per_fit, cfg.model, run.model_optimizer
        )
        row.update(model_train_loss=fit["train_loss"], model_val_mse=fit["val_mse"])
        logger.log_scalar("model/val_mse", fit["val_mse"], step)
        if cfg.model.steps_per_fit:
            logger.log_scalar("model/train_loss", fit["train_loss"], step)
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
