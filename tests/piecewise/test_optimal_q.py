"""`OptimalQValue`: the batched exact Q*_t against a plain per-stage evaluation of the pieces."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from boots_trl import keys
from boots_trl.envs import expressivity_mdp, paper_semi_rand_mdp
from boots_trl.piecewise import OptimalQValue, optimal_q_module, solve


def per_stage_q(solution, state: torch.Tensor, step: torch.Tensor) -> torch.Tensor:
    """Reference: ``Q*_t(s, a)`` by a plain loop over stages, 0 outside ``0 <= t < H``."""
    values = torch.zeros(*state.shape, len(solution.stages[0].q), dtype=torch.float64)
    for t, stage in enumerate(solution.stages):
        q = torch.stack([f(state.double()) for f in stage.q], dim=-1)
        values = torch.where((step == t).unsqueeze(-1), q, values)
    return values


@pytest.mark.parametrize("make_mdp", [paper_semi_rand_mdp, lambda: expressivity_mdp(4)])
def test_matches_the_pieces_at_every_step(make_mdp):
    solution = solve(make_mdp())
    generator = torch.Generator().manual_seed(0)
    state = torch.rand(4096, generator=generator, dtype=torch.float64)
    state[:4] = torch.tensor([0.0, -0.05, 1.0, 1.07], dtype=torch.float64)  # edges, outside
    step = torch.randint(-1, solution.horizon + 2, (4096,), generator=generator)
    value = OptimalQValue(solution)(state.unsqueeze(-1), step.unsqueeze(-1))
    torch.testing.assert_close(
        value, per_stage_q(solution, state, step), rtol=0, atol=1e-10
    )  # shift: ulps
    assert (value[step >= solution.horizon] == 0).all()


def test_tensordict_module_batch_shapes_and_dtype():
    solution = solve(paper_semi_rand_mdp())
    module = optimal_q_module(solution)
    obs = torch.rand(3, 5, 2)  # float32, a trailing time feature that Q* ignores
    steps = torch.zeros(3, 5, 1, dtype=torch.long)
    out = module(TensorDict({keys.OBSERVATION: obs, keys.STEP_COUNT: steps}, [3, 5]))
    value = out[keys.ACTION_VALUE]
    assert value.shape == (3, 5, 2) and value.dtype == torch.float32
    expected = torch.stack([torch.as_tensor(f(obs[..., 0].double())) for f in solution.q], -1)
    torch.testing.assert_close(value, expected.float())
    # V*_0 = max_a Q*_0 integrates to the optimal return
    grid = (torch.arange(200_000, dtype=torch.float64) + 0.5) / 200_000
    v0 = OptimalQValue(solution)(grid.unsqueeze(-1), torch.zeros(200_000, 1)).amax(-1)
    assert abs(v0.mean().item() - solution.optimal_return) < 1e-6
