"""``torch.compile`` with an eager fallback: the planner's rollouts and the SAC loss use it.

Public torch API only: a compile failure is told from a bug in the compiled function by
running it eagerly (a bug fails there too), and a function that needs room for many graphs
gets its own copy of the code (dynamo keeps graphs, and counts its recompile limit, per code
object) instead of a raised global limit.
"""

from __future__ import annotations

import types
import warnings
from collections.abc import Callable
from typing import Any


def code_copy(fn: Callable) -> Callable:
    """``fn`` with a code object of its own: a fresh dynamo cache and recompile limit."""
    return types.FunctionType(
        fn.__code__.replace(), fn.__globals__, fn.__name__, fn.__defaults__, fn.__closure__
    )


class CompiledOrEager:
    """``torch.compile(fn, **options)``, called; where this machine cannot compile (no C++
    compiler, no triton) one ``RuntimeWarning`` and ``fn`` eagerly from then on.

    An exception from the compiled call is re-run eagerly: raised again there, it is the
    function's own error and propagates (the eager traceback); gone, it was the compiler's,
    and this object warns once and stays eager."""

    def __init__(self, fn: Callable, name: str, off_switch: str, **options: Any) -> None:
        import torch

        self.eager = fn
        self.compiled: Callable | None = torch.compile(fn, **options)
        self.name = name  # who compiles, for the warning: "BootsPlanner(compile=True)"
        self.off_switch = off_switch  # how to silence it: "compile=False"

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        if self.compiled is None:
            return self.eager(*args, **kwargs)
        try:
            return self.compiled(*args, **kwargs)
        except Exception as error:
            result = self.eager(*args, **kwargs)  # raises the function's own errors
            warnings.warn(
                f"{self.name}: torch.compile failed on this machine "
                f"({type(error).__name__}: {str(error)[:200]}); running eagerly from now on "
                f"({self.off_switch} silences this)",
                RuntimeWarning,
                stacklevel=2,
            )
            self.compiled = None
            return result


def inference_options(device: object) -> dict:
    """Inductor options for a no-grad graph on ``device`` (the planner's CEM iteration).

    CPU: ``cpp_wrapper`` (the graph's ~200 GEMM calls made from generated C++, not Python;
    1.04x on a HalfCheetah-sized plan, docs/planner.md). Other devices: inductor's defaults.
    Graph rewrites through inductor's private pass API live in ``bench/inductor_passes.py``."""
    import torch

    if torch.device(device).type != "cpu":
        return {}
    return {"cpp_wrapper": True}
