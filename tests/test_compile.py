"""`boots_trl/compile.py`: `CompiledOrEager` keeps the graphs it is given room for;
the library's inductor options are public ones."""

from __future__ import annotations

import warnings

import torch


def test_compiled_or_eager_keeps_more_graphs_than_dynamos_default_during_its_calls():
    """``CompiledOrEager(recompile_limit=N)``: up to ``N`` graphs of one function (the planner
    asks 64: one per shape, horizon, method and first / later iteration), where dynamo's
    default of 8 would run the 9th shape eagerly; its global limit is restored after."""
    import torch._dynamo.config as dynamo_config
    from torch._dynamo.utils import counters

    from boots_trl.compile import CompiledOrEager

    def graphs_for_ten_shapes(double, limit):  # each call its own function: its own graphs
        fn = CompiledOrEager(double, "t", "off", limit, backend="eager", dynamic=False)
        counters.clear()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # dynamo's warning at its limit
            for n in range(1, 11):
                torch.testing.assert_close(fn(torch.ones(n)), torch.full((n,), 2.0))
        return counters["stats"]["unique_graphs"]

    default = dynamo_config.recompile_limit
    assert graphs_for_ten_shapes(lambda x: x * 2, None) == default == 8
    assert graphs_for_ten_shapes(lambda x: x + x, 16) == 10
    assert dynamo_config.recompile_limit == default


def test_library_inductor_options_are_public_ones():
    """The library compiles the CEM iteration with public inductor options only (the graph
    passes through inductor's private API are a bench experiment, bench/inductor_passes.py)."""
    from boots_trl.compile import inference_options

    assert inference_options("cpu") == {"cpp_wrapper": True}
    assert inference_options("cuda") == {}
