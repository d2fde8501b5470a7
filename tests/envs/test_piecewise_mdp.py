"""The paper's MDP definitions: factories, validation and the batched torch functions."""

from __future__ import annotations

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
from boots_trl.piecewise import PiecewiseLinear

ALL_MDPS = [
    expressivity_mdp(5),
    lipschitz_expressivity_mdp(5),
    rand_mdp(3),
    semi_rand_mdp(4),
    paper_semi_rand_mdp(),
]


@pytest.mark.parametrize("mdp", ALL_MDPS, ids=lambda m: m.name)
def test_torch_functions_match_piecewise_definitions(mdp):
    generator = torch.Generator().manual_seed(0)
    obs = torch.rand(3, 7, 1, generator=generator, dtype=torch.float64)
    obs[0, :3, 0] = torch.tensor([0.0, 0.5, 1.0 / 3.0], dtype=torch.float64)
    action = torch.randint(mdp.num_actions, (3, 7), generator=generator)
    next_obs, reward = mdp.dynamics(obs, action), mdp.reward(obs, action)
    assert next_obs.shape == reward.shape == (3, 7, 1)
    states = obs[..., 0].numpy()
    for a in range(mdp.num_actions):
        mask = (action == a).numpy()
        np.testing.assert_allclose(
            next_obs[..., 0].numpy()[mask], mdp.dynamics_functions[a](states[mask])
        )
        np.testing.assert_allclose(
            reward[..., 0].numpy()[mask], mdp.reward_functions[a](states[mask])
        )
    assert ((next_obs >= 0) & (next_obs < 1)).all()
    # action given as [..., 1] or one-hot gives the same answer; float32 works
    torch.testing.assert_close(mdp.dynamics(obs, action[..., None]), next_obs)
    one_hot = torch.nn.functional.one_hot(action, mdp.num_actions).bool()
    torch.testing.assert_close(mdp.dynamics(obs, one_hot), next_obs)
    torch.testing.assert_close(mdp.reward(obs.float(), action), reward.float())


def test_expressivity_dynamics_are_binary_shifts():
    """`def:MDP`: f(s,0) = 2s mod 1, f(s,1) = 2s + 2^-H mod 1, exactly in float64."""
    H = 6
    mdp = expressivity_mdp(H)
    states = np.random.default_rng(0).integers(0, 2**40, size=5000) / 2**40
    states = np.concatenate((states, [0.5 - 2.0 ** -(H + 1), (2 - 2.0**-H) / 2, 0.5]))
    np.testing.assert_array_equal(mdp.dynamics_functions[0](states), (2 * states) % 1)
    np.testing.assert_array_equal(mdp.dynamics_functions[1](states), (2 * states + 2.0**-H) % 1)
    gamma = 1 - 1 / H
    expected = (states >= 0.5) - 2 * (gamma ** (H - 1) - gamma**H)
    np.testing.assert_allclose(mdp.reward_functions[1](states), expected, atol=1e-15)
    assert mdp.gamma == gamma and mdp.num_actions == 2 and mdp.horizon == 2 * H


def test_lipschitz_dynamics_are_clips_with_one_identified_with_zero():
    H = 5
    mdp = lipschitz_expressivity_mdp(H)
    kappa = 2.0**-H
    states = np.random.default_rng(1).random(5000)
    for action, offset in enumerate((0.0, -1.0, kappa, kappa - 1, kappa - 2)):
        clipped = np.clip(2 * states + offset, 0, 1)
        expected = np.where(clipped == 1.0, 0.0, clipped)
        np.testing.assert_allclose(mdp.dynamics_functions[action](states), expected, atol=1e-15)
    assert mdp.num_actions == 5


def test_generators_follow_the_paper_and_are_seeded():
    rng = np.random.default_rng(7)
    kinks = [np.sort(rng.uniform(size=2)), None]
    values0 = rng.uniform(size=4)
    mdp = rand_mdp(7)
    np.testing.assert_allclose(mdp.dynamics_functions[0].breaks, [0, *kinks[0], 1])
    np.testing.assert_allclose(
        mdp.dynamics_functions[0](mdp.dynamics_functions[0].breaks[:-1]), values0[:3]
    )
    assert rand_mdp(7).dynamics_functions[1].equals(mdp.dynamics_functions[1])
    assert not rand_mdp(8).dynamics_functions[0].equals(mdp.dynamics_functions[0])
    # a Generator is consumed: two draws give two different MDPs
    generator = np.random.default_rng(0)
    first, second = semi_rand_mdp(generator), semi_rand_mdp(generator)
    assert not first.dynamics_functions[0].equals(second.dynamics_functions[0])
    for seed in range(50):
        for f in semi_rand_mdp(seed).dynamics_functions:
            np.testing.assert_allclose(f.breaks, np.arange(4) / 3)
            at_kinks = np.append(f.left_values, f.right_limits[-1])
            assert np.all(at_kinks[::2] >= 0.65) and np.all(at_kinks[::2] < 1.0)
            assert np.all(at_kinks[1::2] < 0.35)
        assert semi_rand_mdp(seed).horizon == 10 and semi_rand_mdp(seed).gamma == 1.0


def test_paper_semi_rand_mdp_is_the_listed_one():
    mdp = paper_semi_rand_mdp()
    f0, f1 = mdp.dynamics_functions
    x = np.array([0.0, 0.1, 0.333, 0.5, 0.667, 0.9])
    listed0 = np.select(
        [x < 0.333, x < 0.667],
        [(0.131 - 0.690) * x / 0.333 + 0.690, (0.907 - 0.131) * (x - 0.333) / 0.334 + 0.131],
        (0.079 - 0.907) * (x - 0.667) / 0.333 + 0.907,
    )
    listed1 = np.select(
        [x < 0.333, x < 0.667],
        [(0.134 - 0.865) * x / 0.333 + 0.865, (0.750 - 0.134) * (x - 0.333) / 0.334 + 0.134],
        (0.053 - 0.750) * (x - 0.667) / 0.333 + 0.750,
    )
    np.testing.assert_allclose(f0(x), listed0, atol=1e-12)
    np.testing.assert_allclose(f1(x), listed1, atol=1e-12)
    np.testing.assert_allclose(mdp.reward_functions[1](x), x)


def _identity():
    return PiecewiseLinear.identity()


@pytest.mark.parametrize(
    ("build", "error", "message"),
    [
        (lambda: PiecewiseLinearMDP((), (), 3), ValueError, "at least one action"),
        (
            lambda: PiecewiseLinearMDP((_identity(),), (_identity(), _identity()), 3),
            ValueError,
            "1 dynamics and 2 reward",
        ),
        (
            lambda: PiecewiseLinearMDP(
                (PiecewiseLinear.from_lines([0, 1], [2], [0]),), (_identity(),), 3
            ),
            ValueError,
            "leaves the state space",
        ),
        (
            lambda: PiecewiseLinearMDP((PiecewiseLinear.constant(1.0),), (_identity(),), 3),
            ValueError,
            "leaves the state space",
        ),
        (
            lambda: PiecewiseLinearMDP(
                (PiecewiseLinear.from_lines([0, 1], [-1], [0.5]),), (_identity(),), 3
            ),
            ValueError,
            "leaves the state space",
        ),
        (
            lambda: PiecewiseLinearMDP((_identity(),), (_identity(),), 0),
            ValueError,
            "horizon must be >= 1",
        ),
        (
            lambda: PiecewiseLinearMDP((_identity(),), (_identity(),), 3, gamma=0.0),
            ValueError,
            "gamma must be in",
        ),
        (
            lambda: PiecewiseLinearMDP(([0, 1],), (_identity(),), 3),
            TypeError,
            "must be a PiecewiseLinear",
        ),
        (lambda: expressivity_mdp(3), ValueError, "H must be > 3"),
        (lambda: rand_mdp(1.5), TypeError, "seed must be an int"),
    ],
)
def test_invalid_definitions_raise_named_errors(build, error, message):
    with pytest.raises(error, match=message):
        build()


def test_identity_map_is_a_valid_dynamics():
    mdp = PiecewiseLinearMDP(
        (_identity(),), (_identity(),), 3
    )  # s -> s approaches 1 only as a limit
    assert mdp.num_actions == 1


def test_bad_actions_raise_named_errors():
    mdp = paper_semi_rand_mdp()
    obs = torch.rand(4, 1)
    with pytest.raises(ValueError, match="does not match observation batch shape"):
        mdp.dynamics(obs, torch.zeros(5, dtype=torch.long))
    with pytest.raises(ValueError, match=r"actions must lie in \[0, 1\]"):
        mdp.reward(obs, torch.full((4,), 2))
    with pytest.raises(TypeError, match="integer indices"):
        mdp.dynamics(obs, torch.zeros(4, 3))


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_nonfinite_states_and_one_hot_actions_raise(bad):
    """NaN/inf states used to index past the pieces (IndexError); now a ValueError names them."""
    mdp = paper_semi_rand_mdp()
    obs = torch.tensor([[0.2], [bad], [0.7]], dtype=torch.float64)
    action = torch.tensor([0, 1, 1])
    for fn in (mdp.dynamics, mdp.reward):
        with pytest.raises(ValueError, match="states must be finite, got 1 NaN/inf of 3"):
            fn(obs, action)
    for outside in (2.0, -0.1):  # the last / first piece would extrapolate (or wrap) silently
        states = torch.tensor([[0.2], [outside], [0.7]], dtype=torch.float64)
        with pytest.raises(ValueError, match=r"must lie in the state space \[0, 1\), got values"):
            mdp.dynamics(states, action)
    good = torch.tensor([[0.2], [0.5], [0.7]], dtype=torch.float64)
    one_hot = torch.nn.functional.one_hot(action, 2).double()
    torch.testing.assert_close(mdp.dynamics(good, one_hot), mdp.dynamics(good, action))
    for broken in (one_hot * bad, one_hot * 0.5, one_hot + 1.0):
        with pytest.raises(ValueError, match="exactly one 1"):
            mdp.dynamics(good, broken)
