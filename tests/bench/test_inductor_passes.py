"""The CPU inductor graph passes of bench/inductor_passes.py (an experiment outside the
library: they use inductor's private pass API): same values as the graph they rewrite."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import torch
from torch import nn

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
inductor_passes = pytest.importorskip("inductor_passes")  # a torch without the pass API
cpu_inference_passes = inductor_passes.cpu_inference_passes
share_broadcast_rows = inductor_passes.share_broadcast_rows
unfuse_bias_into_pointwise = inductor_passes.unfuse_bias_into_pointwise
with_inductor_passes = inductor_passes.with_inductor_passes


def test_unfuse_bias_into_pointwise_moves_only_float32_biases_before_pointwise_ops():
    """The CPU inductor pass of ``compile=True`` (bench/inductor_passes.py): ``addmm`` feeding a
    ReLU becomes ``mm + add`` (same values), the output layer's (no pointwise user) and a
    bf16 layer's stay ``addmm``."""
    from torch.fx.experimental.proxy_tensor import make_fx

    torch.manual_seed(0)
    net = nn.Sequential(nn.Linear(3, 8), nn.ReLU(), nn.Linear(8, 2))
    x = torch.randn(5, 3)
    for dtype, unfused in ((torch.float32, 1), (torch.bfloat16, 0)):
        module = net.to(dtype)
        graph_module = make_fx(module)(x.to(dtype))
        unfuse_bias_into_pointwise()(graph_module.graph)
        graph_module.recompile()
        targets = [node.target for node in graph_module.graph.nodes]
        assert targets.count(torch.ops.aten.mm.default) == unfused
        assert targets.count(torch.ops.aten.addmm.default) == 2 - unfused
        torch.testing.assert_close(graph_module(x.to(dtype)), module(x.to(dtype)))


def _matmul_shapes(graph: torch.fx.Graph) -> list[tuple[tuple[int, ...], tuple[int, ...]]]:
    """``(input shape, weight shape)`` of every ``mm`` / ``addmm`` in ``graph``."""
    matmuls = (torch.ops.aten.mm.default, torch.ops.aten.addmm.default)
    return [
        tuple(tuple(arg.meta["val"].shape) for arg in node.args[-2:])
        for node in graph.nodes
        if node.op == "call_function" and node.target in matmuls
    ]


def test_share_broadcast_rows_multiplies_a_root_state_once_per_root():
    """The CPU inductor pass `share_broadcast_rows`: a first layer on ``cat([norm(root
    expanded over N candidates), action])`` multiplies the observation block on one row per
    root (``M x D`` instead of ``M N x D``), the action block on every row; the outputs equal
    the eager model's. Inputs with nothing broadcast, broadcast blocks mixed with a per-row
    tensor before the cat, and bf16 matmuls are left alone."""
    from torch.fx.experimental.proxy_tensor import make_fx

    torch.manual_seed(0)
    roots, candidates, obs_dim, act_dim, hidden = 3, 7, 5, 2, 8
    first, last = nn.Linear(obs_dim + act_dim, hidden), nn.Linear(hidden, obs_dim)
    mean, std = torch.randn(obs_dim), torch.rand(obs_dim) + 0.5

    def model(obs, action):  # the shape of `NormalizedDeltaDynamics`
        features = torch.cat([(obs - mean) / std, action.clamp(-1, 1)], -1)
        return obs + last(torch.relu(first(features)))

    def jittered(obs, action):  # a per-row term inside the observation block: not shared
        return model(obs + 1e-3 * action.sum(-1, keepdim=True), action)

    root = torch.randn(roots, 1, obs_dim).expand(roots, candidates, obs_dim)
    action = torch.randn(roots, candidates, act_dim)
    cases = (
        (model, root, 1),
        (model, root.contiguous(), 0),  # the same values, but nothing says they are shared
        (jittered, root, 0),
    )
    share = share_broadcast_rows()
    for fn, obs, rewrites in cases:
        for unfuse in (False, True):  # the first layer as addmm, or mm + add (after unfuse)
            graph_module = make_fx(fn)(obs, action)
            if unfuse:
                unfuse_bias_into_pointwise()(graph_module.graph)
            before = _matmul_shapes(graph_module.graph)
            share(graph_module.graph)
            graph_module.recompile()
            assert share.rewrites == rewrites
            torch.testing.assert_close(graph_module(obs, action), fn(obs, action))
            if rewrites:
                rows = roots * candidates
                assert before[0] == ((rows, obs_dim + act_dim), (obs_dim + act_dim, hidden))
                assert _matmul_shapes(graph_module.graph) == [
                    ((roots, obs_dim), (obs_dim, hidden)),  # once per root
                    ((rows, act_dim), (act_dim, hidden)),
                    ((rows, hidden), (hidden, obs_dim)),
                ]
            else:
                assert _matmul_shapes(graph_module.graph) == before
    # bf16 (autocast's precision) is left alone: the GEMM rounds the whole sum once
    half = nn.Linear(obs_dim + act_dim, hidden).bfloat16()
    graph_module = make_fx(lambda obs, a: half(torch.cat([obs, a], -1)))(
        root[:, :1].bfloat16().expand_as(root), action.bfloat16()
    )
    share(graph_module.graph)
    assert share.rewrites == 0


def test_with_inductor_passes_adds_the_passes_to_the_planner_options_for_its_block():
    import boots_trl.planners.cem as cem

    cache = cem._COMPILED_ITERATIONS
    assert "post_grad_custom_post_pass" not in cem.inference_options("cpu")
    with with_inductor_passes():
        options = cem.inference_options("cpu")
        assert options["post_grad_custom_post_pass"] is cpu_inference_passes()
        assert options["cpp_wrapper"] is True
        assert cem.inference_options("cuda") == {}
        assert cem._COMPILED_ITERATIONS == {} and cem._COMPILED_ITERATIONS is not cache
    assert cem.inference_options("cpu") == {"cpp_wrapper": True}
    assert cem._COMPILED_ITERATIONS is cache
