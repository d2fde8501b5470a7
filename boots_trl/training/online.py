"""The online MuJoCo trainer: collect, update, evaluate (policy and BOOTS), log, checkpoint.

The shape of TD-MPC2's ``trainer/online_trainer.py``: :func:`build_run` makes everything a run
holds (envs, agent, model, replay, checkpointer) and restores the newest checkpoint on resume;
:class:`OnlineTrainer` runs the loop with the algorithm's ``update(run, batch)`` and optional
``before_updates(run, logger)`` hook (MBSAC's model pretraining) passed in
(:mod:`boots_trl.training.algorithms`). TorchRL parts throughout: ``Collector``,
``ReplayBuffer``, ``TensorboardLogger``, ``torchrl.checkpoint``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch
from tensordict import TensorDictBase
from torchrl.checkpoint import Checkpoint, GlobalRNGState, StopOnSignal
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.envs import ExplorationType
from torchrl.record.loggers import TensorboardLogger
from tqdm import tqdm

from boots_trl import keys
from boots_trl.agents.sac import make_sac
from boots_trl.compat import OLD_REPLAY_COMPONENT
from boots_trl.config import config_to_dict, log_config
from boots_trl.models import make_dynamics_model, make_model_optimizer
from boots_trl.provenance import provenance
from boots_trl.seeding import eval_env_seed, train_env_seed
from boots_trl.training.boots_eval import (
    RETURNS_LAYOUT,
    final_metrics,
    log_final_metrics,
    run_evaluation,
)
from boots_trl.training.checkpoints import (
    FilledReplayBuffer,
    RunStateAdapter,
    VerifiedRunCheckpointer,
)
from boots_trl.training.config import FIRST_HPARAMS, SacBootsConfig, run_hparams
from boots_trl.training.loop import quiet_torchrl
from boots_trl.training.run import OnlineRun, RunState
from boots_trl.training.run_dir import (
    EVALUATIONS_FILE,
    SPEED_TAG,
    check_checkpoint_matches,
    tensorboard_dir,
    training_seconds,
    write_atomic,
)

Update = Callable[["OnlineRun", TensorDictBase], "TensorDictBase | None"]
Hook = Callable[["OnlineRun", TensorboardLogger], None]
LOSS_NAMES = ("qvalue", "actor", "alpha")
Q_STATISTICS = (keys.Q_VALUE, keys.Q_TARGET)  # the last update's, as train/q_value, q_target
# logged where the update returns them: MBSAC's model loss and its imagined rewards' mean
OPTIONAL_STATISTICS = {"loss_model": "loss/model", "virtual_reward": "train/virtual_reward"}
BUNDLES_DIR = "bundles"  # <run_dir>/bundles/<name>/: evaluation bundles (bundle_every)


def build_run(cfg: SacBootsConfig, resume_from: Path | None = None) -> OnlineRun:
    """Envs, agent, model, buffer and checkpointer; restores ``resume_from`` when given.

    ``resume_from`` is a verified checkpoint folder (:func:`~boots_trl.training.run_dir.
    prepare_run_dir` picks the newest intact one); checkpoints are saved with checksums and
    the replay buffer at its filled size.
    """
    from boots_trl.envs import group_indices, make_mujoco_env, position_indices

    if resume_from is not None:  # a hand-edited config.json: one line, not a shape error
        check_checkpoint_matches(
            config_to_dict(cfg), config_to_dict(type(cfg)()), resume_from, f"run_dir {cfg.run_dir}"
        )
    quiet_torchrl()
    name = cfg.env.removesuffix("-v5")
    device = torch.device(cfg.device)
    env = make_mujoco_env(
        name, sim_state=False, max_episode_steps=cfg.max_episode_steps, device=device
    )
    eval_env = make_mujoco_env(
        name, sim_state=False, max_episode_steps=cfg.eval.max_steps, device=device
    )
    sac_cfg = cfg.sac
    # the positions and the named groups, merged with any indices the user named
    ignored = set(sac_cfg.ignored_observation_indices) | set(
        group_indices(name, cfg.agent_ignored_groups)
    )
    if cfg.position_blind_agent:
        ignored |= set(position_indices(name))
    sac_cfg = dataclasses.replace(sac_cfg, ignored_observation_indices=tuple(sorted(ignored)))
    agent = make_sac(env, sac_cfg)
    obs_dim = int(env.observation_spec[keys.OBSERVATION].shape[-1])
    act_dim = int(env.full_action_spec_unbatched[keys.ACTION].shape[-1])
    model = make_dynamics_model(cfg.model, obs_dim, act_dim).to(device)
    model_optimizer = make_model_optimizer(model, cfg.model)
    buffer = ReplayBuffer(storage=LazyTensorStorage(cfg.buffer_size, device=device))
    state = RunState()
    checkpoint = Checkpoint(
        loss=agent.loss,
        model=model,
        model_optimizer=model_optimizer,
        replay=FilledReplayBuffer(buffer),
        **{OLD_REPLAY_COMPONENT: buffer},  # restored from earlier checkpoints, never saved
        rng=GlobalRNGState(),
        config=config_to_dict(cfg),  # the resolved config, with every checkpoint (not restored)
        **{f"optimizer_{k}": opt for k, opt in agent.optimizers.items()},
    )
    checkpoint.register("run_state", state, adapter=RunStateAdapter())  # JSON, as a dict was
    checkpointer = VerifiedRunCheckpointer(
        checkpoint,
        directory=Path(cfg.run_dir) / "checkpoints",
        interval=cfg.checkpoint_interval,
        exclude=(OLD_REPLAY_COMPONENT,),
        optional=("replay", OLD_REPLAY_COMPONENT),
        resume_path=resume_from,
        keep_every=cfg.checkpoint_keep_every,
    )
    resumed = bool(checkpointer.restore())
    return OnlineRun(
        cfg, env, eval_env, agent, model, model_optimizer, buffer, state, checkpointer, resumed
    )


def earlier_evaluations(run: OnlineRun) -> list[dict]:
    """The evaluations a resumed run made up to its checkpoint (from ``evaluations.json``)."""
    path = Path(run.cfg.run_dir) / EVALUATIONS_FILE
    if not run.resumed or not path.is_file():
        return []
    try:
        evaluations = json.loads(path.read_text())["evaluations"]
    except (ValueError, KeyError):  # unreadable: set aside, named, never overwritten
        damaged = path.with_name(EVALUATIONS_FILE + ".damaged")
        path.replace(damaged)
        tqdm.write(f"[resume] {path} is unreadable: moved to {damaged}", file=sys.stderr)
        return []
    return [e for e in evaluations if e.get("frames", 0) <= run.state.frames]


class ResumableTensorboardLogger(TensorboardLogger):
    """TorchRL's ``TensorboardLogger`` whose writer purges steps ``>= purge_step``.

    A resumed run restarts from its checkpoint's step; what the previous process logged
    after that step (an evaluation after the last checkpoint) is hidden, as TensorBoard's
    ``SummaryWriter(purge_step=...)`` does, so no step appears twice.
    """

    def __init__(self, exp_name: str, log_dir: str, purge_step: int | None = None) -> None:
        self.purge_step = purge_step
        super().__init__(exp_name=exp_name, log_dir=log_dir)

    def _create_experiment(self):
        from torch.utils.tensorboard import SummaryWriter

        return SummaryWriter(
            log_dir=str(Path(self.log_dir) / self.exp_name), purge_step=self.purge_step
        )


def make_logger(run: OnlineRun, recipe: str) -> TensorboardLogger:
    """The run's one TensorBoard run, in the run directory itself
    (:func:`~boots_trl.training.run_dir.tensorboard_dir`). A fresh run logs its config as
    text, the settings that tell runs apart (:func:`~boots_trl.training.config.run_hparams`)
    as hparams with the ``final/*`` metrics it will write, and the custom-scalars charts that
    put the policy's, BOOTS's and the oracle's returns in one chart."""
    purge = run.state.frames + 1 if run.resumed else None
    folder = tensorboard_dir(run.cfg.run_dir)
    logger = ResumableTensorboardLogger(folder.name, str(folder.parent), purge_step=purge)
    if not run.resumed:
        cfg = run.cfg
        params = run_hparams(cfg, recipe)
        log_config(logger, cfg, recipe, final_metrics(cfg.eval), params, FIRST_HPARAMS)
        logger.experiment.add_custom_scalars(RETURNS_LAYOUT)
    return logger


class OnlineTrainer:
    """Collect with the agent's actor, ``update`` after the warm-up, evaluate, checkpoint.

    ``before_updates(run, logger)`` runs once when the random warm-up ends (recorded in the
    checkpoint, so a resume does not repeat it).
    """

    def __init__(
        self, run: OnlineRun, update: Update, *, recipe: str, before_updates: Hook | None = None
    ) -> None:
        self.run, self.cfg, self.update = run, run.cfg, update
        self.recipe, self.before_updates = recipe, before_updates
        self.logger = make_logger(run, recipe)
        run.logger = self.logger
        self.start_frames = run.state.frames
        self.history: list[dict] = earlier_evaluations(run)
        self.losses: dict[str, list[float]] = {name: [] for name in LOSS_NAMES}
        self.interrupted: str | None = None  # the signal that stopped the run early
        from boots_trl.envs.mujoco_log import set_mujoco_log_dir

        set_mujoco_log_dir(self.cfg.run_dir)  # MuJoCo's warnings: the run's, not the cwd's
        self.oracle = None
        if self.cfg.eval.oracle:
            from boots_trl.envs import OracleDynamics

            self.oracle = OracleDynamics(run.env_name, sim_state_key=None)

    def earlier_train_seconds(self) -> float | None:
        """Wall seconds the processes before this one trained: the checkpoint's record, or, for
        a checkpoint written before runs recorded it, the run's TensorBoard events to its step
        (``None``, and no time recorded from here on, when they are gone too)."""
        state = self.run.state
        if not self.start_frames or state.train_seconds:
            return state.train_seconds
        earlier = training_seconds(self.cfg.run_dir, up_to=self.start_frames)
        if earlier is None:
            print(f"[resume] {self.cfg.run_dir}: the training time before {self.start_frames} "
                  "env steps is not recorded; its bundles will not state a wall time")  # fmt: skip
        state.train_seconds = earlier
        return earlier

    def train(self) -> dict:
        """Run to ``total_frames`` (from the restored step on resume); the summary dict."""
        cfg, run = self.cfg, self.run
        run.env.set_seed(train_env_seed(cfg.seed, self.start_frames))
        run.eval_env.set_seed(eval_env_seed(cfg.seed))
        if run.resumed:
            tqdm.write(
                f"[resume] from the checkpoint at {self.start_frames} env steps "
                f"({run.state.updates} updates) in {cfg.run_dir}",
                file=sys.stderr,
            )
        start = self.started = time.perf_counter()
        remaining = cfg.total_frames - self.start_frames
        if remaining > 0:
            with StopOnSignal() as run.stop:
                self._loop(remaining)
                run.checkpointer.save(run.state.frames, force=True)
            run.stop = None
        last = self.history[-1] if self.history else None
        if last is not None and last["frames"] > self.start_frames:  # evaluated by this process
            log_final_metrics(self.logger, cfg.eval, last)
        if self.interrupted:
            tqdm.write(
                f"[{self.interrupted}] stopped at {run.state.frames} env steps; checkpoint "
                f"written: continue with resume=true run_dir={cfg.run_dir}"
            )
        self.logger.experiment.flush()
        return self.summary(time.perf_counter() - start)

    def _loop(self, remaining: int) -> None:
        cfg, run = self.cfg, self.run
        collector = Collector(
            run.env,
            run.agent.actor,
            frames_per_batch=cfg.frames_per_batch,
            total_frames=remaining,
            init_random_frames=max(0, cfg.init_random_frames - self.start_frames),
            exploration_type=ExplorationType.RANDOM,
            auto_register_policy_transforms=False,
        )
        bar = tqdm(
            total=cfg.total_frames, initial=self.start_frames, desc="env steps", mininterval=2
        )
        tic = time.perf_counter()
        earlier_seconds = self.earlier_train_seconds()  # the processes that ran it before this one
        try:
            for data in collector:
                if earlier_seconds is not None:
                    run.state.train_seconds = earlier_seconds + time.perf_counter() - tic
                self.step(data.reshape(-1).exclude("loc", "scale"))
                bar.update(data.numel())
                if self.losses["qvalue"]:  # the critics' loss, not a Q value
                    bar.set_postfix_str(f"q_loss {self.losses['qvalue'][-1]:.3g}", refresh=False)
                frames = run.state.frames
                seconds = time.perf_counter() - tic
                self.logger.log_scalar(SPEED_TAG, (frames - self.start_frames) / seconds, frames)
                if run.stopping:  # SIGINT / SIGTERM: this batch is stored, checkpoint and stop
                    self.interrupted = run.stop.signal_name
                    break
        finally:
            collector.shutdown()
            bar.close()

    def step(self, data: TensorDictBase) -> None:
        """One collected batch: store, log episodes, update, evaluate when due, checkpoint."""
        cfg, run, state = self.cfg, self.run, self.run.state
        run.buffer.extend(data)
        state.frames += data.numel()
        frames = state.frames
        self._log_episodes(data, frames)
        if frames >= cfg.init_random_frames and self.before_updates is not None:
            if not state.warmed_up:
                self.before_updates(run, self.logger)  # on the random warm-up data only
                state.warmed_up = True
        if frames > cfg.init_random_frames:
            self._log_losses(self.update(run, data), frames)
        self.logger.log_scalar("train/updates", state.updates, frames)
        self.logger.log_scalar("train/replay_size", len(run.buffer), frames)
        if frames // cfg.eval.interval > state.evals and not run.stopping:
            state.evals = frames // cfg.eval.interval
            self.history.append(run_evaluation(run, self.oracle, self.logger, frames))
            self._write_evaluations()
        run.checkpointer.save(frames)
        if cfg.bundle_every and frames % cfg.bundle_every == 0:
            self._write_bundle(frames)

    def _write_bundle(self, frames: int) -> None:
        """``<run_dir>/bundles/<env>-<algo>-s<seed>-<steps>/``: the agent and model at
        ``frames``, with the evaluation made at this step (if any)."""
        from boots_trl.training.bundle import BundleError, bundle_name, write_bundle

        cfg = self.cfg
        evaluation = next((e for e in self.history if e["frames"] == frames), None)
        name = bundle_name(cfg.env, self.recipe, cfg.seed, frames)
        try:
            path = write_bundle(self.run, Path(cfg.run_dir) / BUNDLES_DIR / name, self.recipe,
                                evaluation)  # fmt: skip
        except (BundleError, OSError) as error:  # the training goes on; the checkpoint holds it
            tqdm.write(f"[bundle] not written at {frames} env steps: {error}", file=sys.stderr)
            return
        tqdm.write(f"[bundle] {path}")

    def _write_evaluations(self) -> None:
        """``<run_dir>/evaluations.json``: every evaluation so far with its episodes (a small
        data file to commit; checkpoints are not)."""
        payload = {
            "recipe": self.recipe,
            "config": config_to_dict(self.cfg),
            "provenance": provenance(time.perf_counter() - self.started),
            "evaluations": self.history,
        }
        write_atomic(Path(self.cfg.run_dir) / EVALUATIONS_FILE, json.dumps(payload, indent=1))

    def _log_episodes(self, data: TensorDictBase, frames: int) -> None:
        done = data[keys.NEXT, keys.DONE].squeeze(-1)
        if not done.any():
            return
        self.run.state.episodes += int(done.sum())
        episode_return = data[keys.NEXT, "episode_reward"][done].mean()
        length = data[keys.NEXT, keys.STEP_COUNT][done].float().mean()
        self.logger.log_scalar("train/return", float(episode_return), frames)
        self.logger.log_scalar("train/episode_length", float(length), frames)

    def _log_losses(self, losses: TensorDictBase | None, frames: int) -> None:
        if losses is None:
            return
        for name in LOSS_NAMES:
            self.losses[name].append(float(losses[f"loss_{name}"]))
            self.logger.log_scalar(f"loss/{name}", self.losses[name][-1], frames)
        self.logger.log_scalar("train/alpha", float(losses["alpha"]), frames)
        for name in Q_STATISTICS:  # CleanRL's qf_values: mean Q(s, a) and TD target of the batch
            self.logger.log_scalar(f"train/{name}", float(losses[name]), frames)
        for key, tag in OPTIONAL_STATISTICS.items():  # what only some updates report (MBSAC)
            if key in losses.keys():
                self.logger.log_scalar(tag, float(losses[key]), frames)

    def summary(self, seconds: float) -> dict:
        """What ``main`` returns (and the recipe prints)."""
        state = self.run.state
        return {
            "frames": state.frames,
            "start_frames": self.start_frames,
            "updates": state.updates,
            "history": self.history,
            "losses": self.losses,
            "finite_losses": all(math.isfinite(v) for vs in self.losses.values() for v in vs),
            "seconds": seconds,
            "steps_per_second": (state.frames - self.start_frames) / max(seconds, 1e-9),
            "config": config_to_dict(self.cfg),
            "resumed": self.run.resumed,
            "replay_size": len(self.run.buffer),
            "run_dir": str(self.cfg.run_dir),
            "interrupted": self.interrupted,
        }
