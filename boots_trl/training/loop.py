"""Collect-and-train loop shared by the toy recipes (`app:implement_toy`)."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

from tensordict import TensorDictBase
from torchrl.collectors import Collector
from torchrl.envs import EnvBase

from boots_trl import keys

# the agents' pieces, exported with the loop (``boots_trl.training.make_replay_buffer``, ...)
from boots_trl.agents.imagination import imagine_rollouts  # noqa: F401
from boots_trl.agents.updates import gradient_step, make_replay_buffer  # noqa: F401


def quiet_torchrl() -> None:
    """TorchRL's INFO lines ("Initialized LazyTensorStorage ...") would break progress bars."""
    logging.getLogger("torchrl").setLevel(logging.WARNING)


def horizon_as_terminal(batch: TensorDictBase) -> TensorDictBase:
    """Treat the end of the H-step episode as terminal for the learner (Q_H = 0).

    The env reports the time limit as ``truncated`` (correct for a time-aware agent). The
    paper's DQN follows the PyTorch tutorial, which stores no next state at episode end, i.e.
    a terminal; without it a stationary Q with gamma = 1 bootstraps past the horizon forever.
    """
    next_td = batch.get(keys.NEXT)
    next_td.set(keys.TERMINATED, next_td.get(keys.TERMINATED) | next_td.get(keys.TRUNCATED))
    return batch


@dataclass
class CollectionStats:
    """Progress of :func:`collect_and_train` passed to the callbacks."""

    batches: int = 0
    trajectories: int = 0
    frames: int = 0
    train_return: float = float("nan")  # mean undiscounted return of the last batch's episodes


def collect_and_train(
    env: EnvBase,
    policy: Callable,
    num_trajectories: int,
    on_batch: Callable[[TensorDictBase, CollectionStats], None],
    *,
    before_batch: Callable[[CollectionStats], None] | None = None,
    progress: Callable[[int], None] | None = None,
) -> CollectionStats:
    """Run a TorchRL ``Collector`` over ``num_trajectories`` full episodes of a batched env.

    One collector batch is one episode of each of the env's ``N`` copies (``N * H`` frames),
    so "trajectories" (the x-axis of `fig:random-MDP`) advance by ``N`` per batch.
    ``before_batch(stats)`` runs before each batch is collected (e.g. set epsilon from the
    episode count, refit a model); ``on_batch(data, stats)`` gets the ``[N, H]`` batch with
    the horizon marked terminal (extend the buffer, run updates, evaluate).
    """
    num_envs = int(env.batch_size.numel())
    horizon = int(env.mdp.horizon)
    if num_trajectories < num_envs:
        raise ValueError(
            f"num_trajectories ({num_trajectories}) must be >= the env's batch ({num_envs})"
        )
    num_batches = num_trajectories // num_envs
    collector = Collector(
        env,
        policy,
        frames_per_batch=num_envs * horizon,
        total_frames=num_batches * num_envs * horizon,
        auto_register_policy_transforms=False,
    )
    stats = CollectionStats()
    if before_batch is not None:
        before_batch(stats)
    try:
        for data in collector:
            data = horizon_as_terminal(data)
            stats.batches += 1
            stats.trajectories += num_envs
            stats.frames += data.numel()
            rewards = data.get((keys.NEXT, keys.REWARD))
            stats.train_return = float(rewards.sum() / num_envs)
            on_batch(data, stats)
            if progress is not None:
                progress(num_envs)
            if before_batch is not None and stats.batches < num_batches:
                before_batch(stats)
    finally:
        collector.shutdown()
    return stats
