"""``torch.compile`` with an eager fallback: the planner's rollouts and the SAC loss use it."""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from torch._inductor.custom_graph_pass import CustomGraphPass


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


@functools.cache
def unfuse_bias_into_pointwise() -> CustomGraphPass:
    """An inductor post-grad pass that moves a CPU ``addmm``'s bias add into the pointwise
    kernel after it (the ReLU, tanh, ... that reads it), as inductor itself does on GPUs only.

    On CPU ``aten.addmm`` first copies the bias into its output (``beta = 1``): ~25-30 us per
    500 x 200 layer, a tenth of its GEMM; added inside the ReLU kernel that reads that output
    anyway it costs almost nothing. Use as ``torch.compile(fn, options={
    "post_grad_custom_post_pass": unfuse_bias_into_pointwise()})``; cached, so the pass (and
    its ``uuid``, inductor's cache key) is the same object on every call."""
    import torch
    from torch._inductor.custom_graph_pass import CustomGraphPass
    from torch._inductor.fx_passes.post_grad import is_pointwise_use

    addmm = torch.ops.aten.addmm.default

    class BiasIntoPointwise(CustomGraphPass):
        def __call__(self, graph: torch.fx.Graph) -> None:
            for node in list(graph.nodes):
                if node.op != "call_function" or node.target is not addmm or node.kwargs:
                    continue  # alpha / beta other than 1 stay fused
                value = node.meta.get("val")
                # float32 only: bf16 / fp16 keep the bias in the GEMM's float32 accumulator
                if value is None or value.device.type != "cpu" or value.dtype != torch.float32:
                    continue
                if not node.users or not all(is_pointwise_use(use) for use in node.users):
                    continue  # nothing pointwise to fuse the add into
                bias, mat1, mat2 = node.args
                with graph.inserting_before(node):
                    product = graph.call_function(torch.ops.aten.mm.default, (mat1, mat2))
                    total = graph.call_function(torch.ops.aten.add.Tensor, (product, bias))
                product.meta, total.meta = dict(node.meta), dict(node.meta)
                node.replace_all_uses_with(total)
                graph.erase_node(node)

        def uuid(self) -> str:
            return "boots_trl.unfuse_bias_into_pointwise.v2"

    return BiasIntoPointwise()


def inference_options(device: object) -> dict:
    """Inductor options for a no-grad graph on ``device`` (the planner's CEM iteration).

    CPU: `unfuse_bias_into_pointwise` and ``cpp_wrapper`` (the graph's ~200 GEMM calls made
    from generated C++, not Python): 1.11x and 1.04x on a HalfCheetah-sized plan, 1.06x
    together on a Humanoid-sized one (docs/planner.md). Other devices: inductor's defaults."""
    import torch

    if torch.device(device).type != "cpu":
        return {}
    return {"post_grad_custom_post_pass": unfuse_bias_into_pointwise(), "cpp_wrapper": True}
