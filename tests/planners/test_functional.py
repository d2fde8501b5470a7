"""The planner's pure tensor maths (`boots_trl/planners/functional.py`, with
`objective_weights` from the settings module) against brute force, hand computation and
TorchRL's ``TanhNormal``."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Categorical

from boots_trl import keys
from boots_trl.planners import BootsPlanner, CallableTransition, functional, reparametrise
from tests.planners.helpers import LQR_STATES, RandomProblem, brute_force, tanh_actor


def test_objective_weights():
    assert functional.objective_weights(3, 0.5) == ([1.0, 0.5, 0.25], 0.125)
    assert functional.objective_weights(3, 0.5, "authors") == ([1.0, 1.0, 0.0], 1.0)
    assert functional.objective_weights(0, 0.9) == ([], 1.0)
    with pytest.raises(ValueError, match="k must be >= 0"):
        functional.objective_weights(-1, 0.9)
    with pytest.raises(ValueError, match="needs horizon k >= 1"):
        functional.objective_weights(0, 0.9, "authors")
    with pytest.raises(ValueError, match="objective must be one of"):
        functional.objective_weights(1, 0.9, "bogus")


def test_action_sequences_and_cem_update():
    seqs = functional.action_sequences(3, 2)
    assert seqs.tolist() == [[i, j] for i in range(3) for j in range(3)]
    samples = torch.arange(12.0).reshape(1, 4, 3, 1)  # [M, N, K, d]
    scores = torch.tensor([[0.0, 3.0, 2.0, 1.0]])
    mean, std = functional.cem_update(
        torch.zeros(1, 3, 1), torch.ones(1, 3, 1), samples, scores, 2, 0.5
    )
    elites = samples[0, [1, 2]]
    torch.testing.assert_close(mean[0], 0.5 * elites.mean(0))
    torch.testing.assert_close(std[0], 0.5 + 0.5 * elites.std(0, correction=0))
    shifted, _ = functional.shift_warm_start(mean, std, torch.zeros(1), torch.ones(1))
    torch.testing.assert_close(shifted[0, :2], mean[0, 1:])
    assert shifted[0, 2].item() == 0.0


@pytest.mark.parametrize(
    ("num_actions", "k", "objective"),
    [(2, 0, "paper"), (2, 1, "paper"), (3, 2, "paper"), (2, 4, "paper"), (3, 3, "authors")],
)
def test_exhaustive_matches_brute_force(num_actions, k, objective):
    problem = RandomProblem(num_actions, seed=k + 10 * num_actions)
    obs = torch.rand(4, 2, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    gamma = 0.8
    planner = BootsPlanner(
        CallableTransition(problem.dynamics, problem.reward, problem.done),
        problem.q,
        action_spec=Categorical(num_actions),
        horizon=k,
        gamma=gamma,
        objective=objective,
    )
    expected = brute_force(problem, obs, num_actions, k, gamma, objective)
    weights = functional.objective_weights(k, gamma, objective)
    terminal = "previous" if objective == "authors" else "max"
    q_fn = lambda s, h: planner.model.q(s, None, h)  # noqa: E731
    got = functional.exhaustive_search(
        obs, planner.model.step, q_fn, num_actions, k, *weights, terminal
    )
    torch.testing.assert_close(got, expected, rtol=1e-10, atol=1e-10)
    out = planner(TensorDict({keys.OBSERVATION: obs}, [4]))
    torch.testing.assert_close(out[keys.ACTION], expected.argmax(-1))
    torch.testing.assert_close(out[planner.planner_key, "value"][:, 0], expected.amax(-1))


def test_a_cem_iteration_with_kept_elites_refits_to_the_union():
    """`functional.cem_iteration` with ``kept``: the kept candidates join the new ones with
    the scores they had (equal to scoring them afresh), the refit uses the elites of the
    union (checked by sorting), and the next kept set is the union's best."""
    target = torch.tensor([0.3, -0.7])

    def score_fn(roots, samples):  # [M, N, K, d] -> scores [M, N], first action [M, N, d]
        return -(samples - target).pow(2).sum((-1, -2)), samples[..., 0, :]

    gen = torch.Generator().manual_seed(0)
    mean, std = torch.zeros(2, 1, 2), torch.ones(2, 1, 2)
    roots = torch.zeros(2, 1, 1)
    noise = torch.randn(2, 30, 1, 2, generator=gen)
    *_, mean1, std1, kept = functional.cem_iteration(
        roots, noise, mean, std, score_fn, 6, 0.5, num_kept=4
    )
    kept_samples, kept_scores, kept_first = kept
    assert kept_samples.shape == (2, 4, 1, 2)
    torch.testing.assert_close(kept_scores, score_fn(roots, kept_samples)[0])
    torch.testing.assert_close(kept_first, kept_samples[:, :, 0])
    first_scores = score_fn(roots, mean.unsqueeze(1) + std.unsqueeze(1) * noise)[0]
    torch.testing.assert_close(kept_scores, first_scores.sort(1, descending=True).values[:, :4])

    noise2 = torch.randn(2, 26, 1, 2, generator=gen)
    scores, first, mean2, std2, kept2 = functional.cem_iteration(
        roots, noise2, mean1, std1, score_fn, 6, 0.5, kept=kept, num_kept=4
    )
    union = torch.cat([kept_samples, mean1.unsqueeze(1) + std1.unsqueeze(1) * noise2], 1)
    assert scores.shape == (2, 30)
    torch.testing.assert_close(scores, score_fn(roots, union)[0])
    torch.testing.assert_close(first, union[:, :, 0])
    order = scores.argsort(1, descending=True)
    elites = torch.stack([union[m, order[m, :6]] for m in range(2)])
    torch.testing.assert_close(mean2, 0.5 * mean1 + 0.5 * elites.mean(1))
    torch.testing.assert_close(std2, 0.5 * std1 + 0.5 * elites.std(1, correction=0))
    torch.testing.assert_close(kept2[1], scores.sort(1, descending=True).values[:, :4])
    assert (kept2[1][:, 0] >= kept_scores[:, 0]).all()  # the best seen is never lost


def test_reduce_member_returns_exact():
    returns = torch.tensor([[[1.0], [3.0], [-2.0], [4.0]]])  # candidates (1, 3) and (-2, 4)
    mean = functional.reduce_member_returns(returns, 2, "mean")
    worst = functional.reduce_member_returns(returns, 2, "min")
    lcb = functional.reduce_member_returns(returns, 2, "lcb", lcb_coef=0.5)
    torch.testing.assert_close(mean, torch.tensor([[[2.0], [1.0]]]))
    torch.testing.assert_close(worst, torch.tensor([[[1.0], [-2.0]]]))
    torch.testing.assert_close(lcb, torch.tensor([[[1.5], [-0.5]]]))  # std 1 and 3
    with pytest.raises(ValueError, match="member reduction"):
        functional.reduce_member_returns(returns, 2, "max")


def test_reparametrise_matches_tanh_normal():
    policy = tanh_actor(-2.0, 2.0)
    td = TensorDict({keys.OBSERVATION: LQR_STATES}, [4])
    dist = policy.get_dist(td)
    torch.testing.assert_close(
        reparametrise(dist, torch.zeros(4, 1, dtype=torch.float64)), dist.deterministic_sample
    )
    noise = torch.randn(4, 1, dtype=torch.float64)
    root = dist.root_dist
    expected = 2.0 * torch.tanh(root.loc + root.scale * noise)
    torch.testing.assert_close(reparametrise(dist, noise), expected)
