"""Tests of :func:`boots_trl.envs.monte_carlo_return` (`envs/monte_carlo.py`) against
the exact solver."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from tensordict.nn import TensorDictModule

from boots_trl.envs import PiecewiseLinearMDPEnv, monte_carlo_return
from boots_trl.keys import ACTION, OBSERVATION
from boots_trl.piecewise import evaluate_policy, solve


@pytest.fixture(scope="module")
def solution(mdp):
    return solve(mdp)


def test_monte_carlo_optimal_nonstationary_policy(mdp, solution):
    estimate = monte_carlo_return(mdp, list(solution.policies), num_states=100_000, seed=0)
    assert estimate.num_states == 100_000 and estimate.std_error > 0
    assert abs(estimate.mean - solution.optimal_return) < 4 * estimate.std_error


def test_monte_carlo_stationary_policy(mdp, solution):
    policy = solution.policy  # pi*_0 used at every step: stationary, sub-optimal
    exact = evaluate_policy(mdp, policy)
    estimate = monte_carlo_return(mdp, policy, num_states=100_000, seed=1)
    assert abs(estimate.mean - exact) < 4 * estimate.std_error
    assert exact < solution.optimal_return


def test_monte_carlo_policy_forms_agree(mdp, solution):
    """The same policy as PiecewiseConstant, callable, TensorDict module: identical estimates."""
    policy = solution.policy
    reference = monte_carlo_return(mdp, policy, num_states=2_000, seed=5)
    as_callable = monte_carlo_return(mdp, lambda obs: policy(obs[:, 0])[:, None], 2_000, seed=5)
    as_module = monte_carlo_return(
        mdp, TensorDictModule(lambda obs: policy(obs[..., 0]), [OBSERVATION], [ACTION]), 2_000, 5
    )
    with_time = monte_carlo_return(mdp, policy, 2_000, seed=5, time_feature=True)
    per_step = monte_carlo_return(mdp, [policy] * mdp.horizon, 2_000, seed=5)
    for other in (as_callable, as_module, with_time, per_step):
        assert other == reference


def test_monte_carlo_accepts_torchrls_random_policy(mdp):
    """TorchRL's ``RandomPolicy`` (TensorDict in and out) against a uniform random callable."""
    from torchrl.envs.utils import RandomPolicy

    env = PiecewiseLinearMDPEnv(mdp, [4])
    torch.manual_seed(0)
    torchrl_random = monte_carlo_return(mdp, RandomPolicy(env.action_spec), 20_000, seed=3)
    generator = torch.Generator().manual_seed(1)
    by_hand = monte_carlo_return(
        mdp, lambda obs: torch.randint(0, 2, obs.shape[:1], generator=generator), 20_000, seed=4
    )
    spread = (torchrl_random.std_error**2 + by_hand.std_error**2) ** 0.5
    assert abs(torchrl_random.mean - by_hand.mean) < 4 * spread


def test_monte_carlo_discount(mdp, solution):
    discounted = dataclasses.replace(mdp, gamma=0.5)
    exact = evaluate_policy(discounted, solution.policy)
    estimate = monte_carlo_return(mdp, solution.policy, num_states=20_000, seed=2, gamma=0.5)
    assert abs(estimate.mean - exact) < 4 * estimate.std_error


def test_monte_carlo_bad_input(mdp, solution):
    with pytest.raises(ValueError, match="one PiecewiseConstant per step"):
        monte_carlo_return(mdp, list(solution.policies)[:3], num_states=10)
    with pytest.raises(TypeError, match="policy must be"):
        monte_carlo_return(mdp, 3, num_states=10)
    with pytest.raises(ValueError, match="num_states"):
        monte_carlo_return(mdp, solution.policy, num_states=1)
    with pytest.raises(ValueError, match="gamma"):
        monte_carlo_return(mdp, solution.policy, num_states=10, gamma=1.5)
