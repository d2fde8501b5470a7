"""Exact linear pieces of a 1-D-input ReLU network (`sec:random_mdp`, `thm:competitive_ratio`).

A ReLU MLP of one scalar input is piecewise linear in that input. We propagate the pieces
exactly through the layers: on each current piece every hidden pre-activation is affine,
``z_j(s) = a_j + b_j s``; it changes sign at ``s = -a_j / b_j``; inserting all such crossings
splits the pieces so that every unit has a fixed on/off state on each new piece, and the ReLU
then keeps or zeroes the affine map. All pieces and units are handled at once (numpy, float64).
The result is returned as :class:`PiecewiseLinear` on [0, 1) (one per output), so the paper's
piece counting (:attr:`PiecewiseLinear.num_pieces`) and :func:`pointwise_max` apply directly.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from boots_trl.piecewise.functions import PiecewiseConstant, PiecewiseLinear, pointwise_max

__all__ = ["from_relu_mlp", "greedy_policy_pieces", "relu_mlp_layers"]


def relu_mlp_layers(module: torch.nn.Module) -> list[torch.nn.Module]:
    """The leaf layers of ``module`` in order; only ``Linear``, ``ReLU`` and ``Identity`` pass."""
    leaves = [m for m in module.modules() if next(m.children(), None) is None]
    allowed = (torch.nn.Linear, torch.nn.ReLU, torch.nn.Identity)
    for layer in leaves:
        if not isinstance(layer, allowed):
            raise TypeError(
                f"from_relu_mlp handles Linear/ReLU/Identity layers only, got "
                f"{type(layer).__name__} in {type(module).__name__}"
            )
    if not any(isinstance(layer, torch.nn.Linear) for layer in leaves):
        raise ValueError(f"{type(module).__name__} has no Linear layer")
    return leaves


def _split_at_zero_crossings(
    breaks: np.ndarray, offsets: np.ndarray, slopes: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Insert every ``s`` where a unit's affine pre-activation crosses zero inside a piece.

    Args:
        breaks: ``[n + 1]`` piece boundaries.
        offsets, slopes: ``[n, d]`` pre-activation ``offsets + slopes * s`` on each piece.

    Returns:
        The refined breaks ``[m + 1]`` and the pre-activations ``[m, d]`` on the refined pieces.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        roots = -offsets / slopes
    inside = (roots > breaks[:-1, None]) & (roots < breaks[1:, None]) & np.isfinite(roots)
    refined = np.union1d(breaks, roots[inside])
    parent = np.searchsorted(breaks, refined[:-1], side="right") - 1
    return refined, offsets[parent], slopes[parent]


def _propagate(
    layers: Sequence[torch.nn.Module], extra_inputs: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Breaks ``[n + 1]`` and the output's affine map ``offsets, slopes`` ``[n, out]``."""
    breaks = np.array([0.0, 1.0])
    offsets = np.concatenate(([0.0], extra_inputs))[None, :]  # x = (s, *extra_inputs)
    slopes = np.zeros_like(offsets)
    slopes[:, 0] = 1.0
    first = True
    for layer in layers:
        if isinstance(layer, torch.nn.Linear):
            weight = layer.weight.detach().cpu().double().numpy()
            if first and weight.shape[1] != offsets.shape[1]:
                raise ValueError(
                    f"the first Linear takes {weight.shape[1]} inputs, but the state plus "
                    f"extra_inputs give {offsets.shape[1]} (extra_inputs={extra_inputs.tolist()})"
                )
            first = False
            bias = (
                np.zeros(weight.shape[0])
                if layer.bias is None
                else layer.bias.detach().cpu().double().numpy()
            )
            offsets, slopes = offsets @ weight.T + bias, slopes @ weight.T
        elif isinstance(layer, torch.nn.ReLU):
            breaks, offsets, slopes = _split_at_zero_crossings(breaks, offsets, slopes)
            middle = 0.5 * (breaks[:-1] + breaks[1:])
            active = offsets + slopes * middle[:, None] > 0
            offsets, slopes = offsets * active, slopes * active
    return breaks, offsets, slopes


def from_relu_mlp(
    module: torch.nn.Module, extra_inputs: Sequence[float] = ()
) -> list[PiecewiseLinear]:
    """Exact ``s -> module(s)`` on [0, 1) as one :class:`PiecewiseLinear` per output.

    ``module`` is a feed-forward stack of ``Linear`` and ``ReLU`` layers of any depth (e.g.
    ``torchrl.modules.MLP(activation_class=nn.ReLU)`` or the network inside a ``QValueActor``).
    Its input is ``(s, *extra_inputs)``: pass fixed extra inputs (such as the time feature
    ``t / H``) to slice a multi-input network along ``s``. A Q-network with ``A`` outputs gives
    ``A`` functions, ``Q(., a)``; the result is exact up to float64 rounding of the weights'
    products (pieces shorter than 1e-12 are merged by :meth:`PiecewiseLinear.canonical`).

    Args:
        module: the ReLU network.
        extra_inputs: values of the inputs after the first, held fixed.

    Returns:
        ``[PiecewiseLinear] * num_outputs`` in canonical form (count with ``.num_pieces``).
    """
    layers = relu_mlp_layers(module)
    extra = np.asarray(extra_inputs, dtype=np.float64).reshape(-1)
    breaks, offsets, slopes = _propagate(layers, extra)
    left_values = offsets + slopes * breaks[:-1, None]
    return [
        PiecewiseLinear._trusted(
            breaks.copy(), left_values[:, j].copy(), slopes[:, j].copy()
        ).canonical()
        for j in range(offsets.shape[1])
    ]


def greedy_policy_pieces(
    module: torch.nn.Module, extra_inputs: Sequence[float] = ()
) -> tuple[list[PiecewiseLinear], PiecewiseLinear, PiecewiseConstant]:
    """``Q(., a)`` per action, ``V = max_a Q`` and the greedy policy ``argmax_a Q`` (exact).

    Ties go to the lowest action, as in :func:`pointwise_max` (``torch.argmax`` agrees except on
    the measure-zero set of exact ties).
    """
    q = from_relu_mlp(module, extra_inputs)
    value, policy = pointwise_max(q)
    return q, value, policy
