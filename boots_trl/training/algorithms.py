"""The algorithms the online trainer runs: SAC and MBSAC, each an update plus optional hooks.

An :class:`Algorithm` names its config class, validation, the ``update(run, batch)`` factory
and the once-only ``before_updates`` hook; :data:`ALGORITHMS` is the registry ``train`` and
``load_run`` look recipe names up in (a new agent registers here, no recipe changes).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from tensordict import TensorDictBase
from torchrl.data import ReplayBuffer
from tqdm import tqdm

from boots_trl import keys
from boots_trl.agents.branched import (
    mixed_batch,
    model_buffer_capacity,
    resize_model_buffer,
    rollout_length,
)
from boots_trl.agents.mbsac import imagine, mbsac_update
from boots_trl.config import config_from_dict, report_to_stderr
from boots_trl.models import fit_with_config
from boots_trl.seeding import seed_globals
from boots_trl.training.config import (
    MbpoBootsConfig,
    MbsacBootsConfig,
    SacBootsConfig,
    validate_mbpo_boots,
    validate_mbsac_boots,
    validate_sac_boots,
)
from boots_trl.training.online import Hook, OnlineTrainer, Update, build_run
from boots_trl.training.run import OnlineRun
from boots_trl.training.run_dir import (
    CONFIG_FILE,
    is_bundle,
    prepare_run_dir,
    read_config_json,
    save_config,
)


def sac_update(run: OnlineRun, data: TensorDictBase) -> TensorDictBase | None:
    """After a collected batch: ``updates_per_frame`` SAC updates on replay samples and
    ``model.updates_per_frame`` dynamics-model steps (the model trained alongside SAC)."""
    cfg = run.cfg
    losses = None
    for _ in run.updates("sac", data.numel(), cfg.updates_per_frame):
        every = cfg.sac.actor_update_every  # CleanRL: n actor steps when step % n == 0
        actor_steps = every if (run.state.updates + 1) % every == 0 else 0
        losses = run.agent.update(run.buffer.sample(cfg.sac.batch_size), actor_steps)
    model_steps = run.due("model", data.numel(), cfg.model.updates_per_frame)
    run.count("model", model_steps)
    if model_steps:
        fit_with_config(
            run.model, run.buffer, model_steps, cfg.model, run.model_optimizer, validate=False
        )
    return losses


def make_model_env(run: OnlineRun, terminations: bool = True):
    """The imagination env over the run's model, with the env's reward (and termination)."""
    from boots_trl.envs import LearnedModelEnv, reward_fn, termination_fn

    name = run.env_name
    obs_dim = int(run.env.observation_spec[keys.OBSERVATION].shape[-1])
    done = termination_fn(name) if terminations else None
    action_spec = run.env.full_action_spec_unbatched[keys.ACTION]
    return LearnedModelEnv(
        run.model, reward_fn(name), done, action_spec, obs_dim, device=run.env.device
    )


def pretrain_model(run: OnlineRun, logger) -> None:
    """Fit the model ``mbsac.pretrain_steps`` steps on the random warm-up data (`alg:mbsac`)."""
    cfg = run.cfg
    fit = fit_with_config(
        run.model, run.buffer, cfg.mbsac.pretrain_steps, cfg.model, run.model_optimizer
    )
    run.log_model_fit(fit, run.state.frames)
    tqdm.write(
        f"[model pretraining] {cfg.mbsac.pretrain_steps} steps: val MSE {fit['val_mse']:.4g}"
    )


def make_mbsac_update(run: OnlineRun) -> Update:
    """``update(run, batch)``: MBSAC's updates for the collected frames (`alg:mbsac`)."""
    model_env = make_model_env(run, run.cfg.mbsac.virtual_terminations)

    def update(run: OnlineRun, data: TensorDictBase) -> TensorDictBase | None:
        cfg = run.cfg
        losses = None
        for _ in run.updates("mbsac", data.numel(), cfg.mbsac.policy_updates_per_step):
            losses = mbsac_update(
                run.agent, run.model, run.model_optimizer, model_env, run.buffer, cfg.mbsac,
                cfg.model,
            )  # fmt: skip
        return losses

    return update


def model_rollout_round(run: OnlineRun, model_env, model_buffer) -> ReplayBuffer:
    """MBPO's round: train the ensemble on the real data, then roll ``rollout_batch_size``
    real states ``k`` steps through it (a random elite and a draw per sample and step) with
    the current policy into the model buffer (resized to the schedule's length)."""
    cfg, state = run.cfg, run.state
    fit = fit_with_config(
        run.model, run.buffer, cfg.mbpo.model_train_steps, cfg.model, run.model_optimizer
    )
    length = rollout_length(cfg.mbpo.rollout_schedule, state.frames / cfg.mbpo.epoch_length)
    model_buffer = resize_model_buffer(model_buffer, model_buffer_capacity(cfg.mbpo, length))
    starts = run.buffer.sample(cfg.mbpo.rollout_batch_size).get(keys.OBSERVATION)
    run.model.set_prediction("sample")
    try:
        model_buffer.extend(imagine(model_env, run.agent.actor, starts, length))
    finally:
        run.model.set_prediction(cfg.model.ensemble_prediction)
    state.model_rounds = state.frames // cfg.mbpo.model_train_interval
    if run.logger is not None:
        frames = state.frames
        run.log_model_fit(fit, frames)
        run.logger.log_scalar("mbpo/rollout_length", length, frames)
        run.logger.log_scalar("mbpo/model_buffer_size", len(model_buffer), frames)
    return model_buffer


def make_mbpo_update(run: OnlineRun) -> Update:
    """``update(run, batch)``: MBPO's model rounds and its ``G`` SAC updates per env step on
    mixed real / model batches (Janner et al. 2019, Alg. 2). The model buffer is not saved
    with checkpoints: after a resume the first update starts a new round."""
    model_env = make_model_env(run)
    holder: dict[str, ReplayBuffer | None] = {"buffer": None}

    def update(run: OnlineRun, data: TensorDictBase) -> TensorDictBase | None:
        cfg = run.cfg
        rounds = run.state.model_rounds
        due = run.state.frames // cfg.mbpo.model_train_interval > (-1 if rounds is None else rounds)
        if due or holder["buffer"] is None:
            holder["buffer"] = model_rollout_round(run, model_env, holder["buffer"])
        losses = None
        for _ in run.updates("mbpo", data.numel(), cfg.mbpo.updates_per_step):
            batch = mixed_batch(
                run.buffer, holder["buffer"], cfg.sac.batch_size, cfg.mbpo.real_ratio
            )
            losses = run.agent.update(batch)
        return losses

    return update


@dataclass(frozen=True)
class Algorithm:
    """What differs between the online agents."""

    config_class: type
    validate: Callable
    make_update: Callable[[OnlineRun], Update]
    before_updates: Hook | None = None


ALGORITHMS: dict[str, Algorithm] = {
    "sac_boots": Algorithm(SacBootsConfig, validate_sac_boots, lambda run: sac_update),
    "mbsac_boots": Algorithm(
        MbsacBootsConfig, validate_mbsac_boots, make_mbsac_update, pretrain_model
    ),
    "mbpo_boots": Algorithm(MbpoBootsConfig, validate_mbpo_boots, make_mbpo_update),
}


def algorithm(recipe: str) -> Algorithm:
    """The registered algorithm ``recipe``; ``KeyError`` listing the known ones."""
    if recipe not in ALGORITHMS:
        raise KeyError(f"unknown algorithm {recipe!r}; known: {sorted(ALGORITHMS)}")
    return ALGORITHMS[recipe]


def train(cfg: SacBootsConfig, recipe: str) -> dict:
    """Validate, build (or resume) the run of ``recipe`` and train it; the summary dict."""
    import torch

    algo = algorithm(recipe)
    cfg = algo.validate(cfg)
    cfg, lock, resume_from = prepare_run_dir(cfg, recipe, report=report_to_stderr)
    try:
        torch.set_num_threads(cfg.threads)
        seed_globals(cfg.seed)  # a resume then restores the checkpoint's generators
        run = build_run(cfg, resume_from)
        save_config(cfg, recipe)
        trainer = OnlineTrainer(
            run, algo.make_update(run), recipe=recipe, before_updates=algo.before_updates
        )
        return trainer.train()
    finally:
        lock.release()


def read_config(run_dir: str | Path) -> tuple[str, object]:
    """``(recipe, config)`` stored in ``run_dir``."""

    path = Path(run_dir) / CONFIG_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: is {run_dir} a sac_boots / mbsac_boots run?")
    payload = read_config_json(path)
    recipe = payload.get("recipe")
    config_class = algorithm(recipe).config_class
    return recipe, config_from_dict(config_class, payload["config"])


def load_run(run_dir: str | Path, device: str | None = None, frames: int | None = None):
    """Rebuild a finished or interrupted run from ``run_dir`` (config.json + newest checkpoint),
    or the agent of an evaluation bundle (:mod:`~boots_trl.training.bundle`).

    ``device`` (optional) loads it onto another device than it was trained on; ``frames``
    (optional) loads the checkpoint written at that env-step count instead of the newest (a
    bundle holds one step: another is refused). Returns the
    :class:`~boots_trl.training.online.OnlineRun` with ``run.recipe`` set.
    """
    from boots_trl.training.bundle import BundleError, refuse_retired
    from boots_trl.training.checkpoints import checkpoint_at, newest_intact_checkpoint

    refuse_retired(run_dir)
    if is_bundle(run_dir):
        run = load_bundle(run_dir, device)
        if frames is not None and frames != run.state.frames:
            raise BundleError(
                f"the bundle {run_dir} holds the agent at {run.state.frames} env steps, "
                f"not {frames}"
            )
        return run
    recipe, cfg = read_config(run_dir)
    cfg = dataclasses.replace(cfg, run_dir=str(run_dir), resume=True)
    if device is not None:
        cfg = dataclasses.replace(cfg, device=device)
    if frames is not None:
        checkpoint = checkpoint_at(Path(run_dir) / "checkpoints", frames)
    else:
        checkpoint = newest_intact_checkpoint(Path(run_dir) / "checkpoints")
    if checkpoint is None:
        raise FileNotFoundError(f"no intact checkpoint under {Path(run_dir) / 'checkpoints'}")
    run = build_run(algorithm(recipe).validate(cfg), checkpoint)
    run.recipe = recipe
    return run


def load_bundle(path: str | Path, device: str | None = None) -> OnlineRun:
    """An :class:`~boots_trl.training.run.OnlineRun` with the bundle's agent and model.

    Its replay buffer is empty and its optimisers are fresh; ``run.bundle`` is the folder and
    ``run.state`` holds the bundle's env steps and updates. Nothing is written anywhere.
    """
    from boots_trl.training.bundle import (
        AGENT_FILE,
        MODEL_FILE,
        check_bundle,
        load_agent,
        read_tensors,
    )

    path = Path(path)
    payload = check_bundle(path)
    recipe = payload["recipe"]
    algo = algorithm(recipe)
    cfg = config_from_dict(algo.config_class, payload["config"])
    cfg = dataclasses.replace(cfg, run_dir=str(path), resume=False)
    if device is not None:
        cfg = dataclasses.replace(cfg, device=device)
    agent_state = read_tensors(path / AGENT_FILE)
    model_state = read_tensors(path / MODEL_FILE)
    run = build_run(algo.validate(cfg))
    load_agent(run, agent_state, path)
    run.model.load_state_dict({k: v.to(run.env.device) for k, v in model_state.items()})
    run.model.eval()
    meta = payload["bundle"]
    run.state.frames, run.state.updates = int(meta["frames"]), int(meta["updates"])
    run.recipe, run.bundle = recipe, path
    return run


def summary_line(recipe: str, summary: dict) -> str:
    """One line a recipe prints at the end: frames, updates, speed, the last evaluation."""
    last = summary["history"][-1] if summary["history"] else {}
    evaluation = ", ".join(
        f"{k}={v:.4g}" for k, v in last.items() if isinstance(v, (int, float))
    )  # the numbers, not the per-episode records
    stopped = f" (stopped by {summary['interrupted']})" if summary.get("interrupted") else ""
    return (
        f"{recipe}: {summary['frames']} frames{stopped}, {summary['updates']} updates, "
        f"{summary['steps_per_second']:.1f} steps/s; last eval: {evaluation or '-'}; run dir "
        f"{summary['run_dir']}"
    )
