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


def test_open_loop_errors_against_exact_answers():
    """A perfect model has zero error; a model off by a constant c per step is off by h * c."""
    from boots_trl.models import open_loop_errors

    torch.manual_seed(0)
    a_mat = torch.eye(2) * 0.9
    actions = torch.rand(20, 2) * 2 - 1
    obs = [torch.randn(2)]
    for a in actions:
        obs.append(obs[-1] @ a_mat.T + a)
    obs = torch.stack(obs)

    def true_model(s, a):
        return s @ a_mat.T + a

    def reward(s, a, s_next):
        return s_next[..., :1]

    rewards = reward(obs[:-1], actions, obs[1:]).squeeze(-1)
    exact = open_loop_errors(true_model, reward, obs, actions, rewards, [1, 3, 5])
    assert [e["h"] for e in exact] == [1, 3, 5]
    assert max(e["state_rms"] + e["reward_sum_mae"] for e in exact) < 1e-5

    c = 0.1
    biased = open_loop_errors(
        lambda s, a: true_model(s, a) + c, reward, obs, actions, rewards, [1, 3]
    )
    # error after j steps: c * (1 + 0.9 + ... + 0.9^(j-1)); the reward sums those for j <= h
    drift = [c * sum(0.9**i for i in range(j)) for j in (1, 2, 3)]
    assert biased[0]["state_rms"] == pytest.approx(drift[0], rel=1e-4)
    assert biased[1]["state_rms"] == pytest.approx(drift[2], rel=1e-4)
    assert biased[1]["reward_sum_mae"] == pytest.approx(sum(drift), rel=1e-4)
    with pytest.raises(ValueError, match="horizons must lie"):
        open_loop_errors(true_model, reward, obs, actions, rewards, [21])
