"""Tests of boots_trl/models/dynamics.py (the learned model of BOOTS-SAC, `alg:boots` step 3)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, ReplayBuffer

from boots_trl.models import DeltaMLPDynamics, RunningNormalizer, fit_dynamics_model


def test_running_normalizer_matches_numpy_over_uneven_batches():
    generator = np.random.default_rng(0)
    data = generator.normal(3.0, [0.5, 2.0, 10.0], size=(1001, 3))
    norm = RunningNormalizer(3)
    for chunk in np.array_split(data, [1, 7, 300, 301, 900]):
        norm.update(torch.as_tensor(chunk, dtype=torch.float32))
    assert int(norm.count) == 1001
    torch.testing.assert_close(norm.mean, torch.as_tensor(data.mean(0)), atol=1e-6, rtol=1e-6)
    torch.testing.assert_close(norm.std, torch.as_tensor(data.std(0)), atol=1e-6, rtol=1e-6)
    x = torch.as_tensor(data[:5], dtype=torch.float32)
    torch.testing.assert_close(norm.denormalize(norm.normalize(x)), x, atol=1e-5, rtol=1e-5)


def test_running_normalizer_errors_and_state_dict():
    with pytest.raises(ValueError, match="dim must be >= 1"):
        RunningNormalizer(0)
    norm = RunningNormalizer(2)
    torch.testing.assert_close(norm.std, torch.ones(2, dtype=torch.float64))
    with pytest.raises(ValueError, match="last dim 3"):
        norm.update(torch.zeros(4, 3))
    norm.update(torch.randn(10, 2))
    copy = RunningNormalizer(2)
    copy.load_state_dict(norm.state_dict())
    torch.testing.assert_close(copy.std, norm.std)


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


def test_delta_model_learns_a_linear_system():
    torch.manual_seed(0)
    buffer, a_mat, b_mat = _linear_buffer(2000)
    model = DeltaMLPDynamics(4, 2, cells=(64, 64))
    optimizer = torch.optim.Adam(model.parameters(), lr=3e-3)
    before = fit_dynamics_model(model, buffer, 0, optimizer=optimizer)
    stats = fit_dynamics_model(model, buffer, 1500, 128, optimizer=optimizer)
    assert stats["val_mse"] < 0.02 * before["val_mse"] and stats["val_mse"] < 0.01
    assert int(model.num_seen) == 2000  # normalisers absorbed each transition once
    obs = torch.randn(7, 4) * 3 + 5
    action = torch.rand(7, 2) * 2 - 1
    with torch.no_grad():
        predicted = model(obs, action)
    true = obs @ a_mat.T + action @ b_mat
    scale = (true - obs).std()
    assert ((predicted - true).abs() / scale).max() < 0.25
    assert predicted.shape == (7, 4)


def test_fit_dynamics_model_errors():
    model = DeltaMLPDynamics(4, 2, cells=(8,))
    buffer = ReplayBuffer(storage=LazyTensorStorage(10))
    with pytest.raises(ValueError, match="holds 0 transitions"):
        fit_dynamics_model(model, buffer, 1)
    full, _, _ = _linear_buffer(10)
    with pytest.raises(KeyError, match="lacks"):
        fit_dynamics_model(model, full, 1, observation_key="obs")
    with pytest.raises(ValueError, match="expected obs"):
        model(torch.zeros(3, 5), torch.zeros(3, 2))
