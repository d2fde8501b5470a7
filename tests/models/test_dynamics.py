"""Tests of boots_trl/models/dynamics.py (the learned model of BOOTS-SAC, `alg:boots`
step 3): fitting, its losses, open-loop errors."""

from __future__ import annotations

import math

import pytest
import torch
from torchrl.data import LazyTensorStorage, ReplayBuffer

from boots_trl.models import (
    DeltaMLPDynamics,
    FixupDynamics,
    fit_dynamics_model,
    normalized_delta_loss,
)
from tests.models.helpers import _linear_buffer


def test_delta_model_learns_a_linear_system():
    torch.manual_seed(0)
    buffer, a_mat, b_mat = _linear_buffer(2000)
    model = DeltaMLPDynamics(4, 2, cells=(64, 64))
    optimizer = torch.optim.Adam(model.parameters(), lr=3e-3)
    before = fit_dynamics_model(model, buffer, 0, optimizer=optimizer)
    stats = fit_dynamics_model(model, buffer, 1500, 128, optimizer=optimizer)
    assert stats["val_mse"] < 0.02 * before["val_mse"] and stats["val_mse"] < 0.01
    assert int(model.num_seen) == 2000  # normalizers absorbed each transition once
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


def test_rms_loss_is_the_mean_of_per_sample_root_mean_squares():
    model = FixupDynamics(2, 1, units=4, num_blocks=1)
    obs, action = torch.zeros(3, 2), torch.zeros(3, 1)
    with torch.no_grad():
        base = model(obs, action)  # ~ zero delta (unfit normalizers: mean 0, std 1)
    errors = torch.tensor([[3.0, 4.0], [0.0, 0.0], [1.0, 1.0]])
    next_obs = base + errors
    with torch.no_grad():
        rms = normalized_delta_loss(model, obs, action, next_obs, "rms")
        mse = normalized_delta_loss(model, obs, action, next_obs, "mse")
    expected_rms = (math.sqrt(12.5) + 0.0 + 1.0) / 3
    assert float(rms) == pytest.approx(expected_rms, abs=1e-4)
    assert float(mse) == pytest.approx((12.5 + 0 + 1) / 3, abs=1e-4)
    with pytest.raises(ValueError, match="loss must be one of"):
        normalized_delta_loss(model, obs, action, next_obs, "huber")
