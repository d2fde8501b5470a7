"""`boots_trl/compile.py`: code copies keep their own graphs, a compile failure falls back to
eager while the function's own errors propagate, and the inductor options are public ones."""

from __future__ import annotations

import warnings

import pytest
import torch


def _graphs_for_ten_shapes(fn) -> int:
    from torch._dynamo.utils import counters  # the test counts graphs; the library does not

    counters.clear()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # dynamo's warning at its recompile limit
        for n in range(1, 11):
            torch.testing.assert_close(fn(torch.ones(n)), torch.full((n,), 2.0))
    return counters["stats"]["unique_graphs"]


def test_a_code_copy_has_its_own_graphs_and_recompile_limit():
    """Dynamo keeps graphs, and its limit of 8, per code object: two compiled wrappers of one
    function share both (the second compiles nothing); a ``code_copy`` starts afresh (the
    planner keeps one per setting, so many settings in a process all stay compiled)."""
    from boots_trl.compile import CompiledOrEager, code_copy

    def double(x):
        return x * 2

    def compiled(fn):
        return CompiledOrEager(fn, "t", "off", backend="eager", dynamic=False)

    assert _graphs_for_ten_shapes(compiled(double)) == 8  # the 9th and 10th ran eagerly
    assert _graphs_for_ten_shapes(compiled(double)) == 0  # the same code: its graphs reused
    assert _graphs_for_ten_shapes(compiled(code_copy(double))) == 8
    copy = code_copy(double)
    assert copy.__code__ is not double.__code__ and copy(torch.ones(2)).tolist() == [2.0, 2.0]


def test_a_compile_failure_falls_back_to_eager_and_a_bug_propagates():
    """An error of the compiled call that eager does not repeat is the compiler's: one warning,
    eager from then on. One that eager repeats is the function's: it propagates, unwarned,
    and the compiled function stays."""
    from boots_trl.compile import CompiledOrEager

    calls = []

    def halve(x):
        calls.append(x)
        if x < 0:
            raise ValueError("x must be >= 0")
        return x / 2

    def broken(x):
        raise RuntimeError("no C++ compiler")

    fn = CompiledOrEager(halve, "t", "t.compile=false", backend="eager")
    fn.compiled = broken
    with pytest.warns(RuntimeWarning, match="no C.. compiler.*eagerly.*t.compile=false"):
        assert fn(4.0) == 2.0
    assert fn.compiled is None and fn(6.0) == 3.0
    fn = CompiledOrEager(halve, "t", "off", backend="eager")
    fn.compiled = halve  # compiles fine: the ValueError is the function's
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match="x must be >= 0"):
            fn(-1.0)
    assert fn.compiled is halve


def test_library_inductor_options_are_public_ones():
    """The library compiles the CEM iteration with public inductor options only (the graph
    passes through inductor's private API are a bench experiment, bench/inductor_passes.py)."""
    from boots_trl.compile import inference_options

    assert inference_options("cpu") == {"cpp_wrapper": True}
    assert inference_options("cuda") == {}
