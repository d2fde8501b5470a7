"""``torch.compile`` with an eager fallback: the planner's rollouts and the SAC loss use it."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any


class CompiledOrEager:
    """``torch.compile(fn, **options)``, called; where this machine cannot compile (no C++
    compiler, no triton) one ``RuntimeWarning`` and ``fn`` eagerly from then on.

    ``recompile_limit``: during its calls dynamo keeps up to this many graphs of ``fn`` (its
    default, 8, is per function: past it dynamo runs ``fn`` eagerly, with one warning)."""

    def __init__(
        self,
        fn: Callable,
        name: str,
        off_switch: str,
        recompile_limit: int | None = None,
        **options: Any,
    ) -> None:
        import torch

        self.eager = fn
        self.compiled: Callable | None = torch.compile(fn, **options)
        self.name = name  # who compiles, for the warning: "BootsPlanner(compile=True)"
        self.off_switch = off_switch  # how to silence it: "compile=False"
        self.recompile_limit = recompile_limit

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        if self.compiled is None:
            return self.eager(*args, **kwargs)
        if self.recompile_limit is None:
            return self._compiled_call(args, kwargs)
        import torch._dynamo.config as dynamo_config

        limit = dynamo_config.recompile_limit  # set and restored: 5 us, a patch() takes 34
        dynamo_config.recompile_limit = max(limit, self.recompile_limit)
        try:
            return self._compiled_call(args, kwargs)
        finally:
            dynamo_config.recompile_limit = limit

    def _compiled_call(self, args: tuple, kwargs: dict) -> Any:
        try:
            return self.compiled(*args, **kwargs)
        except Exception as error:
            from torch._dynamo.exc import BackendCompilerFailed  # InductorError is one too

            if not isinstance(error, BackendCompilerFailed):
                raise
            warnings.warn(
                f"{self.name}: torch.compile failed on this machine ({str(error)[:200]}); "
                f"running eagerly from now on ({self.off_switch} silences this)",
                RuntimeWarning,
                stacklevel=3,  # the caller of __call__
            )
            self.compiled = None
            return self.eager(*args, **kwargs)


def inference_options(device: object) -> dict:
    """Inductor options for a no-grad graph on ``device`` (the planner's CEM iteration).

    CPU: ``cpp_wrapper`` (the graph's ~200 GEMM calls made from generated C++, not Python;
    1.04x on a HalfCheetah-sized plan, docs/planner.md). Other devices: inductor's defaults.
    Graph rewrites through inductor's private pass API live in ``bench/inductor_passes.py``."""
    import torch

    if torch.device(device).type != "cpu":
        return {}
    return {"cpp_wrapper": True}
