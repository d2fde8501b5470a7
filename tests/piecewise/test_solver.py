"""The exact solver against brute force and against the paper's theorems."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch

from boots_trl.envs import (
    PiecewiseLinearMDP,
    expressivity_mdp,
    lipschitz_expressivity_mdp,
    paper_semi_rand_mdp,
    rand_mdp,
    semi_rand_mdp,
)
from boots_trl.piecewise import PiecewiseConstant, evaluate_policy, solve


def brute_force_q0(mdp: PiecewiseLinearMDP, states: np.ndarray, step=None) -> np.ndarray:
    """``Q_0(s, a)`` by enumerating all ``|A|^T`` open-loop action sequences (float64).

    Deterministic dynamics: the best open-loop sequence is optimal. ``step(s, a) -> (r, s')``
    defaults to the MDP's own torch functions.
    """
    if step is None:

        def step(s, a):
            obs = torch.as_tensor(s)[..., None]
            act = torch.as_tensor(a)
            return mdp.reward(obs, act)[..., 0].numpy(), mdp.dynamics(obs, act)[..., 0].numpy()

    sequences = np.array(list(itertools.product(range(mdp.num_actions), repeat=mdp.horizon)))
    s = np.repeat(states[:, None], len(sequences), axis=1)
    total = np.zeros_like(s)
    for t in range(mdp.horizon):  # loop over time only; states x sequences are batched
        reward, s = step(s, np.broadcast_to(sequences[:, t], s.shape).copy())
        total += mdp.gamma**t * reward
    first = sequences[:, 0]
    return np.stack([total[:, first == a].max(1) for a in range(mdp.num_actions)], axis=1)


SMALL_MDPS = [
    *(rand_mdp(seed, horizon=7) for seed in range(4)),
    *(semi_rand_mdp(seed, horizon=7, gamma=0.9) for seed in range(4)),
    paper_semi_rand_mdp(),
    expressivity_mdp(4, horizon=8),
]


@pytest.mark.parametrize("mdp", SMALL_MDPS, ids=lambda m: f"{m.name}-T{m.horizon}-g{m.gamma:.2f}")
def test_solver_matches_brute_force(mdp):
    states = np.random.default_rng(0).random(150)
    expected_q = brute_force_q0(mdp, states)
    sol = solve(mdp)
    q = np.stack([q_a(states) for q_a in sol.q], axis=1)
    np.testing.assert_allclose(q, expected_q, atol=1e-9)
    np.testing.assert_allclose(sol.v(states), expected_q.max(1), atol=1e-9)
    # the policy picks an optimal action wherever the optimum is not a near-tie
    gap = np.abs(expected_q[:, 0] - expected_q[:, 1])
    chosen = expected_q[np.arange(states.size), sol.policy(states)]
    np.testing.assert_allclose(chosen[gap > 1e-9], expected_q.max(1)[gap > 1e-9], atol=1e-9)


def test_lipschitz_solver_matches_brute_force_with_the_true_clip():
    """`def:ext-MDP` with clip on the closed [0, 1]: identifying state 1 with 0 is exact."""
    H, T = 4, 6
    mdp = lipschitz_expressivity_mdp(H, horizon=T)
    kappa, gamma = 2.0**-H, 1 - 1 / H
    offsets = np.array([0.0, -1.0, kappa, kappa - 1, kappa - 2])
    cost = np.array([0, 0, 1, 1, 1]) * 2 * (gamma ** (H - 1) - gamma**H)

    def true_step(s, a):
        reward = ((s >= 0.5) & (s < 1.0)).astype(float) - cost[a]
        return reward, np.clip(2 * s + offsets[a], 0.0, 1.0)

    states = np.random.default_rng(1).random(60)
    expected = brute_force_q0(mdp, states, step=true_step)
    sol = solve(mdp)
    np.testing.assert_allclose(np.stack([q(states) for q in sol.q], 1), expected, atol=1e-9)


def test_optimal_return_is_the_exact_value_of_the_optimal_policy():
    mdp = paper_semi_rand_mdp()
    sol = solve(mdp)
    assert evaluate_policy(mdp, sol.policies) == pytest.approx(sol.optimal_return, abs=1e-10)
    # the first-step policy used at every step is a valid but worse stationary policy
    stationary = evaluate_policy(mdp, sol.policy)
    assert stationary < sol.optimal_return - 1e-3
    # dense check of the exact evaluator: simulate the stationary policy from a fine grid
    states = torch.as_tensor((np.arange(200_000) + 0.5) / 200_000)[:, None]
    total = torch.zeros_like(states)
    for t in range(mdp.horizon):
        action = sol.policy(states[:, 0])
        total += mdp.gamma**t * mdp.reward(states, action)
        states = mdp.dynamics(states, action)
    assert stationary == pytest.approx(total.mean().item(), abs=2e-4)
    for action in range(2):
        constant = PiecewiseConstant.constant(action)
        assert evaluate_policy(mdp, constant) <= sol.optimal_return


def test_stages_describe_later_steps():
    mdp = paper_semi_rand_mdp()
    sol = solve(mdp)
    assert sol.horizon == 10 and sol.stage(9).steps_to_go == 1
    last = sol.stage(9)
    states = np.linspace(0, 0.99, 50)
    np.testing.assert_allclose(last.v(states), states)  # one step to go: r = s
    assert last.num_policy_pieces == 1  # a tie everywhere, broken towards action 0
    # Bellman consistency between consecutive stages, on a grid
    for h in range(mdp.horizon - 1):
        for a in range(2):
            nxt = mdp.dynamics_functions[a](states)
            np.testing.assert_allclose(
                sol.stage(h).q[a](states), states + sol.stage(h + 1).v(nxt), atol=1e-9
            )
    with pytest.raises(ValueError, match=r"stage h must be in \[0, 9\]"):
        sol.stage(10)


def _bit(s: np.ndarray, h: int) -> np.ndarray:
    """``s^{(h)} = floor(2^h s) mod 2`` (`thm:optimal_pi`)."""
    return np.fmod(np.floor(s * 2.0**h), 2.0).astype(np.int64)  # float: exact, no overflow


def closed_form_v_star(s: np.ndarray, H: int, bits: int = 70) -> np.ndarray:
    """`equ:optimal_v`, exact for states with at most ``bits`` binary digits (floats >= 2^-17).

    Beyond the last digit every bit is 0, so the terms for ``h > bits`` are ``gamma^(h-1)``
    and their sum is ``gamma^bits / (1 - gamma)`` in closed form.
    """
    gamma = 1 - 1 / H
    v = sum(gamma ** (h - 1) * _bit(s, h) for h in range(1, H + 1))
    v = v + sum(
        gamma ** (h - 1) * (1 + 2 * (_bit(s, h + 1) - _bit(s, h))) for h in range(H + 1, bits + 1)
    )
    return v + gamma**bits / (1 - gamma) + gamma ** (H - 1) * (2 * _bit(s, H + 1) - 2)


@pytest.mark.parametrize("H", [4, 5, 6])
def test_thm_optimal_pi_closed_form_satisfies_bellman(H):
    """`thm:optimal_pi`: V* of `equ:optimal_v` solves the Bellman equation, pi* = 1[s^(H+1) = 0]."""
    gamma, kappa = 1 - 1 / H, 2.0**-H
    epsilon = 2 * (gamma ** (H - 1) - gamma**H)
    s = np.random.default_rng(H).integers(0, 2**45, size=20_000) / 2**45  # 45 binary digits
    reward = (s >= 0.5).astype(float)
    q0 = reward + gamma * closed_form_v_star((2 * s) % 1, H, bits=46)
    q1 = reward - epsilon + gamma * closed_form_v_star((2 * s + kappa) % 1, H, bits=46)
    v = closed_form_v_star(s, H, bits=46)
    np.testing.assert_allclose(np.maximum(q0, q1), v, rtol=0, atol=1e-12)
    np.testing.assert_array_equal((q1 > q0).astype(int), (_bit(s, H + 1) == 0).astype(int))


@pytest.mark.parametrize("H", [4, 5, 6])
def test_thm_optimal_pi_by_the_exact_solver(H):
    """The finite-horizon solver finds pi* with 2^(H+1) pieces and V* up to gamma^T/(1-gamma)."""
    T = min(3 * H, 16)
    sol = solve(expressivity_mdp(H, horizon=T))
    gamma = 1 - 1 / H
    s = (np.arange(2**14) + 0.37) / 2**14
    np.testing.assert_array_equal(sol.policy(s), (_bit(s, H + 1) == 0).astype(int))
    assert sol.num_policy_pieces == 2 ** (H + 1)
    gap = closed_form_v_star(s, H) - sol.v(s)
    assert gap.min() >= -1e-9  # a finite horizon can only lose (rewards after T are >= 0 here)
    assert gap.max() <= gamma**T / (1 - gamma)


@pytest.mark.parametrize("H", [4, 5])
def test_thm_ext_optimal_pi_holds_with_the_bit_condition_swapped(H):
    """`thm:ext-optimal_pi` as printed has its two cases swapped.

    The printed policy adds kappa (actions 2-4) when s^(H+1) = 1; the truth, as in
    `thm:optimal_pi`, is to add kappa when s^(H+1) = 0. The value function is as printed.
    """
    T = min(3 * H, 16)
    sol = solve(lipschitz_expressivity_mdp(H, horizon=T))
    kappa, gamma = 2.0**-H, 1 - 1 / H
    s = (np.arange(2**14) + 0.37) / 2**14
    keep = np.where(2 * s < 1, 0, 1)  # perform "mod 1" without adding kappa
    add = np.where(2 * s + kappa < 1, 2, np.where(2 * s + kappa < 2, 3, 4))
    printed = np.where(_bit(s, H + 1) == 0, keep, add)
    swapped = np.where(_bit(s, H + 1) == 0, add, keep)
    np.testing.assert_array_equal(sol.policy(s), swapped)
    assert np.mean(sol.policy(s) == printed) == 0.0
    gap = closed_form_v_star(s, H) - sol.v(s)
    assert -1e-9 <= gap.min() and gap.max() <= gamma**T / (1 - gamma)


def test_solver_rejects_bad_horizon():
    with pytest.raises(ValueError, match="horizon must be a positive int"):
        solve(paper_semi_rand_mdp(), horizon=0)
    with pytest.raises(ValueError, match="one map per step"):
        evaluate_policy(paper_semi_rand_mdp(), [PiecewiseConstant.constant(0)] * 3)
