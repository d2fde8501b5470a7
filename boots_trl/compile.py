"""``torch.compile`` with an eager fallback: the planner's rollouts and the SAC loss use it."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any


class CompiledOrEager:
    """``torch.compile(fn, **options)``, called; where this machine cannot compile (no C++
    compiler, no triton) one ``RuntimeWarning`` and ``fn`` eagerly from then on."""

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
            from torch._dynamo.exc import BackendCompilerFailed  # InductorError is one too

            if not isinstance(error, BackendCompilerFailed):
                raise
            warnings.warn(
                f"{self.name}: torch.compile failed on this machine ({str(error)[:200]}); "
                f"running eagerly from now on ({self.off_switch} silences this)",
                RuntimeWarning,
                stacklevel=2,
            )
            self.compiled = None
            return self.eager(*args, **kwargs)
