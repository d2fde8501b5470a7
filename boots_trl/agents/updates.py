"""The toy agents' shared update pieces: a uniform replay buffer and one optimiser step on a
TorchRL loss (used by DQN, MBPO and SLBO; the training loop builds on them)."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import LazyTensorStorage, ReplayBuffer


def make_replay_buffer(capacity: int = 10_000, batch_size: int = 128) -> ReplayBuffer:
    """Uniform replay of `app:implement_toy` (size 1e4, batch 128)."""
    if capacity < 1 or batch_size < 1:
        raise ValueError(f"capacity and batch_size must be >= 1, got {capacity}, {batch_size}")
    return ReplayBuffer(storage=LazyTensorStorage(capacity), batch_size=batch_size)


def gradient_step(
    loss_module: torch.nn.Module, optimizer: torch.optim.Optimizer, batch: TensorDictBase
) -> TensorDictBase:
    """One optimiser step on the sum of a TorchRL loss's ``"loss*"`` entries; detached losses.

    TorchRL losses return their terms separately (``loss_actor``, ``loss_qvalue``, ...); their
    sum is what the paper's agents minimise jointly with one optimiser.
    """
    losses = loss_module(batch)
    names = [name for name in losses.keys() if name.startswith("loss")]
    if not names:
        raise KeyError(f"the loss module wrote no 'loss*' entry; keys: {sorted(losses.keys())}")
    total = sum(losses.get(name) for name in names)
    optimizer.zero_grad()
    total.backward()
    optimizer.step()
    return losses.select(*names).detach()
