"""Inductor graph passes for the planner's compiled CEM iteration on CPU: an experiment.

They use inductor's private pass API (``torch._inductor.custom_graph_pass``,
``torch._inductor.fx_passes``), so they stay out of the library, which may break on a torch
upgrade. ``python bench/planner.py --compile --inductor-passes`` times the compiled planner
with and without them in one run (measured before: the bias pass 1.11x on a
HalfCheetah-sized plan, the shared root rows 1.03x on a Humanoid-sized one).

    from inductor_passes import with_inductor_passes
    with with_inductor_passes():   # planners compiled inside use them
        planner(td)
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Iterator

import torch
from torch._inductor.custom_graph_pass import CustomGraphPass
from torch.fx import Node


@functools.cache
def unfuse_bias_into_pointwise() -> CustomGraphPass:
    """An inductor post-grad pass that moves a CPU ``addmm``'s bias add into the pointwise
    kernel after it (the ReLU, tanh, ... that reads it), as inductor itself does on GPUs only.

    On CPU ``aten.addmm`` first copies the bias into its output (``beta = 1``): ~25-30 us per
    500 x 200 layer, a tenth of its GEMM; added inside the ReLU kernel that reads that output
    anyway it costs almost nothing. Use as ``torch.compile(fn, options={
    "post_grad_custom_post_pass": unfuse_bias_into_pointwise()})``; cached, so the pass (and
    its ``uuid``, inductor's cache key) is the same object on every call."""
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


@functools.cache
def share_broadcast_rows() -> CustomGraphPass:
    """An inductor post-grad pass: a matmul whose input concatenates a block that is the
    same along a batch dim (the root state expanded over the CEM candidates, or a pointwise
    function of it such as its normalisation) multiplies that block once, not once per row.

    ``cat([x, y], -1) @ W = x @ W[:dx] + y @ W[dx:]``, ``x @ W[:dx]`` on one row per root and
    broadcast in the add (same values up to float rounding). A block counts as the same along
    dim ``d`` when its stride there is 0 (an ``expand``) or it is a pointwise op of such
    blocks and of tensors of size 1 there. In a plan's first model step this drops the
    observation columns of the first layer's GEMM, ``D / (D + d)`` of it: 4% of a
    Humanoid-sized plan's FLOPs. Float32 ``mm`` and ``addmm`` (alpha = beta = 1) only: in
    bf16 the two products would each be rounded before the add."""

    aten = torch.ops.aten
    views = (aten.view.default, aten.reshape.default, aten._unsafe_view.default)
    Node = torch.fx.Node

    def val(node: object) -> torch.Tensor | None:
        value = node.meta.get("val") if isinstance(node, Node) else None
        return value if isinstance(value, torch.Tensor) else None

    def fake(arg: object, mode: object) -> object:
        """``arg`` with nodes replaced by their fake values, all in fake mode ``mode``."""
        if isinstance(arg, (list, tuple)):
            return [fake(a, mode) for a in arg]
        value = val(arg)
        if value is None:
            return arg
        if getattr(value, "fake_mode", mode) is not mode:  # e.g. make_fx's constants
            with mode:
                value = torch.empty_strided(
                    value.shape, value.stride(), dtype=value.dtype, device=value.device
                )
        return value

    def call(graph: torch.fx.Graph, target: object, *args: object, **kwargs: object) -> Node:
        """``target(*args)`` as a new node, its ``meta["val"]`` computed on the fake values."""
        node = graph.call_function(target, args, kwargs)
        mode = next(v.fake_mode for v in map(val, node.all_input_nodes) if v is not None)
        with mode:
            node.meta["val"] = target(*fake(args, mode), **kwargs)
        return node

    def compact(graph: torch.fx.Graph, node: object, dim: int, memo: dict) -> Node | None:
        """``node`` cut to size 1 at ``dim`` when its rows there are all equal, else None."""
        value = val(node)
        if value is None or value.ndim <= dim:
            return None
        if value.shape[dim] == 1:
            return node
        if (node, dim) not in memo:
            memo[node, dim] = None
            tags = getattr(node.target, "tags", ())
            if value.stride(dim) == 0:
                memo[node, dim] = call(graph, aten.slice.Tensor, node, dim, 0, 1)
            elif (
                node.op == "call_function"
                and torch.Tag.pointwise in tags
                and torch.Tag.nondeterministic_seeded not in tags
                and not any(isinstance(v, Node) for v in node.kwargs.values())
            ):
                args = []
                for arg in node.args:
                    arg_value = val(arg)
                    arg_dim = -1 if arg_value is None else dim - (value.ndim - arg_value.ndim)
                    # scalars, and tensors broadcasting to dim from the left, pass as they are
                    args.append(arg if arg_dim < 0 else compact(graph, arg, arg_dim, memo))
                    if args[-1] is None:
                        return None
                memo[node, dim] = call(graph, node.target, *args, **node.kwargs)
        return memo[node, dim]

    def share(graph: torch.fx.Graph, node: Node, memo: dict) -> bool:
        """Rewrite ``mm`` / ``addmm`` ``node`` if a block of its input is shared; True if so."""
        if node.kwargs:
            return False  # alpha / beta other than 1
        bias, flat, weight = (None, *node.args) if len(node.args) == 2 else node.args
        if not isinstance(flat, Node) or flat.target not in views:
            return False
        batched = flat.args[0]
        batched_value, flat_value, out_value = val(batched), val(flat), val(node)
        if batched_value is None or flat_value is None or out_value is None:
            return False
        if batched_value.ndim < 2 or batched_value.shape[-1] != flat_value.shape[-1]:
            return False  # the view must merge batch dims only
        if out_value.dtype != torch.float32:
            return False  # bf16 / fp16: one rounding of the whole sum, as the GEMM does it
        last = batched_value.ndim - 1
        is_cat = batched.target is aten.cat.default and batched.args[1:] in ((-1,), (last,))
        parts = list(batched.args[0]) if is_cat else [batched]
        for dim in range(last):
            if batched_value.shape[dim] > 1:
                shared = [compact(graph, part, dim, memo) for part in parts]
                if any(block is not None for block in shared):
                    break
        else:
            return False
        widths = [val(part).shape[-1] for part in parts]
        starts = [sum(widths[:i]) for i in range(len(parts))]
        out_dim = out_value.shape[-1]
        terms = []
        for is_shared in (True, False):
            picked = [i for i, block in enumerate(shared) if (block is not None) == is_shared]
            if not picked:
                continue
            blocks = [shared[i] if is_shared else parts[i] for i in picked]
            rows = [
                call(graph, aten.slice.Tensor, weight, 0, starts[i], starts[i] + widths[i])
                for i in picked
            ]
            block = blocks[0] if len(blocks) == 1 else call(graph, aten.cat.default, blocks, -1)
            rows = rows[0] if len(rows) == 1 else call(graph, aten.cat.default, rows, 0)
            width = sum(widths[i] for i in picked)
            flat_block = call(graph, aten.reshape.default, block, [-1, width])
            product = call(graph, aten.mm.default, flat_block, rows)
            terms.append(
                call(graph, aten.reshape.default, product, [*val(block).shape[:-1], out_dim])
            )
        if len(terms) == 2:
            total = call(graph, aten.add.Tensor, *terms)
        else:  # every block shared: broadcast the one product back over the rows
            total = call(graph, aten.expand.default, terms[0], [*batched_value.shape[:-1], out_dim])
        total = call(graph, aten.reshape.default, total, list(out_value.shape))
        if bias is not None:
            total = call(graph, aten.add.Tensor, total, bias)
        node.replace_all_uses_with(total)
        graph.erase_node(node)
        return True

    matmuls = (aten.mm.default, aten.addmm.default)

    class ShareBroadcastRows(CustomGraphPass):
        rewrites = 0  # matmuls the last call rewrote (tests read it)

        def __call__(self, graph: torch.fx.Graph) -> None:
            memo: dict = {}
            self.rewrites = 0
            for node in list(graph.nodes):
                if node.op == "call_function" and node.target in matmuls:
                    with graph.inserting_before(node):  # after every input of node
                        self.rewrites += share(graph, node, memo)
            graph.eliminate_dead_code()  # rewritten matmuls' inputs, nodes no rewrite used

        def uuid(self) -> str:
            return "boots_trl.share_broadcast_rows.v1"

    return ShareBroadcastRows()


@functools.cache
def cpu_inference_passes() -> CustomGraphPass:
    """`unfuse_bias_into_pointwise`, then `share_broadcast_rows`: the planner's CPU pass."""

    passes = (unfuse_bias_into_pointwise(), share_broadcast_rows())

    class Passes(CustomGraphPass):
        def __call__(self, graph: object) -> None:
            for graph_pass in passes:
                graph_pass(graph)

        def uuid(self) -> str:
            return "+".join(graph_pass.uuid() for graph_pass in passes)

    return Passes()


@contextlib.contextmanager
def with_inductor_passes() -> Iterator[None]:
    """Planners that compile their CEM iteration inside this block add `cpu_inference_passes`
    to the library's CPU inductor options (the block keeps its own cache of compiled
    iterations, so none compiled outside it is reused inside, or the other way round)."""
    import boots_trl.planners.cem as cem

    library_options, library_cache = cem.inference_options, cem._COMPILED_ITERATIONS

    def options(device: object) -> dict:
        found = library_options(device)
        if torch.device(device).type == "cpu":
            found = {**found, "post_grad_custom_post_pass": cpu_inference_passes()}
        return found

    cem.inference_options, cem._COMPILED_ITERATIONS = options, {}
    try:
        yield
    finally:
        cem.inference_options, cem._COMPILED_ITERATIONS = library_options, library_cache
