"""Exact pieces of 1-D ReLU networks (`boots_trl.piecewise.relu`) vs dense evaluation."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from torchrl.modules import MLP

from boots_trl.piecewise import PiecewiseLinear, from_relu_mlp, greedy_policy_pieces


def _random_relu_mlp(seed: int, depth: int, width: int, outputs: int, inputs: int = 1) -> MLP:
    torch.manual_seed(seed)
    net = MLP(
        in_features=inputs,
        out_features=outputs,
        num_cells=[width] * depth,
        activation_class=torch.nn.ReLU,
    ).double()
    with torch.no_grad():  # spread the kinks over [0, 1): default init puts most near 0
        first = net[0]
        first.bias.copy_(-first.weight[:, 0] * torch.rand(width, dtype=torch.float64))
    return net


def _dense(net: torch.nn.Module, states: np.ndarray, extra: tuple[float, ...] = ()) -> np.ndarray:
    x = torch.as_tensor(states, dtype=torch.float64)[:, None]
    if extra:
        x = torch.cat((x, torch.tensor(extra, dtype=torch.float64).expand(len(states), -1)), -1)
    with torch.no_grad():
        return net(x).numpy()


def _brute_force_pieces(values: np.ndarray, step: float, tol: float) -> int:
    """Pieces of a continuous PL function from grid samples: clusters of slope changes + 1."""
    slopes = np.diff(values) / step
    changed = np.flatnonzero(np.abs(np.diff(slopes)) > tol)
    # a kink inside grid cell j changes the slope at both of its edges: one cluster per kink
    clusters = 0 if changed.size == 0 else 1 + int(np.sum(np.diff(changed) > 1))
    return clusters + 1


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 10_000),
    depth=st.integers(1, 3),
    width=st.integers(1, 24),
    outputs=st.integers(1, 3),
)
def test_pieces_match_dense_evaluation(seed, depth, width, outputs):
    net = _random_relu_mlp(seed, depth, width, outputs)
    functions = from_relu_mlp(net)
    assert len(functions) == outputs
    states = np.concatenate((np.random.default_rng(seed).random(2000), [0.0, 0.5, 1 - 1e-9]))
    dense = _dense(net, states)
    for j, function in enumerate(functions):
        assert isinstance(function, PiecewiseLinear)
        np.testing.assert_allclose(function(states), dense[:, j], rtol=1e-10, atol=1e-10)
        # a ReLU net is continuous: no jumps between the exact pieces
        inner = function.breaks[1:-1]
        np.testing.assert_allclose(function.left_limit(inner), function(inner), atol=1e-9)


@pytest.mark.parametrize("depth", [1, 2, 3])
@pytest.mark.parametrize("seed", range(6))
def test_piece_counts_match_brute_force_slope_changes(depth, seed):
    net = _random_relu_mlp(seed, depth, width=6, outputs=2)
    grid_size = 200_001
    step = 1.0 / (grid_size - 1)
    grid = np.linspace(0.0, 1.0, grid_size)
    dense = _dense(net, grid)
    for j, function in enumerate(from_relu_mlp(net)):
        gaps = np.diff(function.breaks)
        slope_jumps = np.abs(np.diff(function.slopes))
        grid_count = _brute_force_pieces(dense[:, j], step, tol=1e-6)
        # a grid can merge kinks closer than a few cells or miss tiny slope changes, never
        # invent one: equality where every kink is resolvable, a lower bound elsewhere
        resolvable = gaps.min() >= 5 * step and (slope_jumps.size == 0 or slope_jumps.min() >= 1e-4)
        if resolvable:
            assert function.num_pieces == grid_count
        else:
            assert grid_count <= function.num_pieces


def test_known_network_pieces():
    # relu(s - 0.25) - relu(s - 0.75) + 0 * relu(s - 0.5): 3 pieces, the 0.5 kink is invisible
    net = torch.nn.Sequential(torch.nn.Linear(1, 3), torch.nn.ReLU(), torch.nn.Linear(3, 1))
    with torch.no_grad():
        net[0].weight.fill_(1.0)
        net[0].bias.copy_(torch.tensor([-0.25, -0.75, -0.5]))
        net[2].weight.copy_(torch.tensor([[1.0, -1.0, 0.0]]))
        net[2].bias.zero_()
    (function,) = from_relu_mlp(net)
    assert function.num_pieces == 3
    np.testing.assert_allclose(function.breaks, [0.0, 0.25, 0.75, 1.0])
    np.testing.assert_allclose(function.slopes, [0.0, 1.0, 0.0], atol=1e-15)


def test_greedy_policy_matches_dense_argmax():
    net = _random_relu_mlp(3, depth=2, width=16, outputs=2)
    q, value, policy = greedy_policy_pieces(net)
    states = np.random.default_rng(0).random(5000)
    dense = _dense(net, states)
    np.testing.assert_allclose(value(states), dense.max(-1), rtol=1e-10, atol=1e-10)
    gap = np.abs(dense[:, 0] - dense[:, 1])
    clear = gap > 1e-8
    np.testing.assert_array_equal(policy(states)[clear], dense.argmax(-1)[clear])
    assert policy.num_pieces <= sum(f.num_pieces for f in q) + 1


def test_extra_inputs_slice_a_two_input_network():
    net = _random_relu_mlp(5, depth=2, width=8, outputs=2, inputs=2)
    states = np.random.default_rng(1).random(1000)
    for t in (0.0, 0.3, 0.9):
        functions = from_relu_mlp(net, extra_inputs=(t,))
        dense = _dense(net, states, (t,))
        for j, function in enumerate(functions):
            np.testing.assert_allclose(function(states), dense[:, j], rtol=1e-10, atol=1e-10)


def test_float32_network_and_errors():
    net = MLP(in_features=1, out_features=2, num_cells=[32], activation_class=torch.nn.ReLU)
    functions = from_relu_mlp(net)
    states = np.linspace(0, 1, 101)[:-1]
    with torch.no_grad():
        dense = net(torch.tensor(states, dtype=torch.float32)[:, None]).double().numpy()
    for j, function in enumerate(functions):
        np.testing.assert_allclose(function(states), dense[:, j], rtol=1e-5, atol=1e-5)
    with pytest.raises(TypeError, match="Tanh"):
        from_relu_mlp(torch.nn.Sequential(torch.nn.Linear(1, 2), torch.nn.Tanh()))
    with pytest.raises(ValueError, match="extra_inputs"):
        from_relu_mlp(net, extra_inputs=(0.5,))
