"""Shared model-test data: a replay buffer of a known linear system, a small seeded
ensemble."""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, ReplayBuffer

from boots_trl.models import GaussianEnsembleDynamics


def _linear_buffer(size: int, seed: int = 0) -> tuple[ReplayBuffer, torch.Tensor, torch.Tensor]:
    generator = torch.Generator().manual_seed(seed)
    a_mat = torch.eye(4) + 0.1 * torch.randn(4, 4, generator=generator)
    b_mat = torch.randn(2, 4, generator=generator)
    obs = 3.0 * torch.randn(size, 4, generator=generator) + 5.0
    action = torch.rand(size, 2, generator=generator) * 2 - 1
    next_obs = obs @ a_mat.T + action @ b_mat
    buffer = ReplayBuffer(storage=LazyTensorStorage(size))
    buffer.extend(
        TensorDict(
            {"observation": obs, "action": action, "next": {"observation": next_obs}}, [size]
        )
    )
    return buffer, a_mat, b_mat


def _model(**kwargs) -> GaussianEnsembleDynamics:
    torch.manual_seed(0)
    defaults = {"num_members": 4, "num_elites": 2, "hidden": 16, "layers": 2}
    defaults["weight_decays"] = (1e-4, 2e-4, 3e-4)
    return GaussianEnsembleDynamics(3, 2, **{**defaults, **kwargs})
