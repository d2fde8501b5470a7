"""Exact piecewise-linear functions on the state space [0, 1) (paper `sec:random_mdp`).

A :class:`PiecewiseLinear` is stored as sorted breakpoints ``0 = x_0 < ... < x_n = 1`` and,
per half-open piece ``[x_i, x_{i+1})``, the value at its left end and its slope:
``f(s) = left_values[i] + slopes[i] * (s - x_i)``. Jumps between pieces are allowed, so
``2s mod 1`` and indicator rewards are represented exactly. Storing left values (rather than
global intercepts) keeps steep pieces accurate after many compositions.

Every operation is a handful of vectorised numpy calls over all pieces at once (no Python loop
over pieces); results are returned in canonical form (:meth:`PiecewiseLinear.canonical`), which
is also how pieces are counted "the paper's way".
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

# Pieces shorter than this are rounding artefacts of composition / crossing points and are
# absorbed into a neighbour (changes the function on a set of measure < 1e-12 per piece).
MIN_PIECE_LENGTH = 1e-12
# Neighbouring pieces merge when slopes and values agree to this relative tolerance.
MERGE_RTOL = 1e-9


def _as_float_array(name: str, values: Any) -> np.ndarray:
    array = np.array(values, dtype=np.float64)  # a private copy: stored read-only
    if array.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array}")
    return array


def _evaluate_numpy(
    breaks: np.ndarray, left_values: np.ndarray, slopes: np.ndarray, states: np.ndarray
) -> np.ndarray:
    """Evaluate pieces at ``states`` (right-continuous; end pieces extrapolate outside [0, 1))."""
    index = np.clip(np.searchsorted(breaks, states, side="right") - 1, 0, slopes.size - 1)
    return left_values[index] + slopes[index] * (states - breaks[index])


@dataclass(frozen=True, eq=False)
class PiecewiseLinear:
    """A piecewise-linear function on [0, 1) with half-open pieces ``[x_i, x_{i+1})``.

    Args:
        breaks: ``[n + 1]`` strictly increasing, ``breaks[0] == 0`` and ``breaks[-1] == 1``.
        left_values: ``[n]`` value at the left end of each piece.
        slopes: ``[n]`` slope of each piece.
    """

    breaks: np.ndarray
    left_values: np.ndarray
    slopes: np.ndarray

    def __post_init__(self) -> None:
        breaks = _as_float_array("breaks", self.breaks)
        left_values = _as_float_array("left_values", self.left_values)
        slopes = _as_float_array("slopes", self.slopes)
        if breaks.size < 2:
            raise ValueError(f"breaks needs at least two entries (0 and 1), got {breaks}")
        if breaks[0] != 0.0 or breaks[-1] != 1.0:
            raise ValueError(
                f"breaks must start at 0 and end at 1 (the state space [0, 1)), got "
                f"first={breaks[0]!r}, last={breaks[-1]!r}"
            )
        if np.any(np.diff(breaks) <= 0):
            bad = int(np.flatnonzero(np.diff(breaks) <= 0)[0])
            raise ValueError(
                f"breaks must be strictly increasing; breaks[{bad}]={breaks[bad]!r} >= "
                f"breaks[{bad + 1}]={breaks[bad + 1]!r}"
            )
        if left_values.size != breaks.size - 1 or slopes.size != breaks.size - 1:
            raise ValueError(
                f"{breaks.size - 1} pieces need {breaks.size - 1} left_values and slopes, got "
                f"{left_values.size} left_values and {slopes.size} slopes"
            )
        for name, array in (("breaks", breaks), ("left_values", left_values), ("slopes", slopes)):
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    # ----------------------------------------------------------------------------- builders
    @classmethod
    def _trusted(
        cls, breaks: np.ndarray, left_values: np.ndarray, slopes: np.ndarray
    ) -> PiecewiseLinear:
        """Internal constructor for arrays produced by our own (validated) operations."""
        function = object.__new__(cls)
        for name, array in (("breaks", breaks), ("left_values", left_values), ("slopes", slopes)):
            array.setflags(write=False)
            object.__setattr__(function, name, array)
        return function

    @classmethod
    def from_lines(
        cls, breaks: Sequence[float], slopes: Sequence[float], intercepts: Sequence[float]
    ) -> PiecewiseLinear:
        """Pieces given as global lines ``slopes[i] * s + intercepts[i]`` on ``[x_i, x_{i+1})``."""
        breaks_a = _as_float_array("breaks", breaks)
        slopes_a = _as_float_array("slopes", slopes)
        intercepts_a = _as_float_array("intercepts", intercepts)
        if intercepts_a.size != slopes_a.size:
            raise ValueError(
                f"slopes and intercepts must have equal lengths, got {slopes_a.size} and "
                f"{intercepts_a.size}"
            )
        if breaks_a.size != slopes_a.size + 1:
            raise ValueError(
                f"{slopes_a.size} pieces need {slopes_a.size + 1} breaks, got {breaks_a.size}"
            )
        return cls(breaks_a, slopes_a * breaks_a[:-1] + intercepts_a, slopes_a)

    @classmethod
    def from_points(cls, kinks: Sequence[float], values: Sequence[float]) -> PiecewiseLinear:
        """The continuous function that linearly connects ``(kinks[i], values[i])``."""
        kinks_a = _as_float_array("kinks", kinks)
        values_a = _as_float_array("values", values)
        if kinks_a.size != values_a.size:
            raise ValueError(
                f"kinks and values must have equal lengths, got {kinks_a.size} and {values_a.size}"
            )
        if kinks_a.size >= 2 and np.any(np.diff(kinks_a) <= 0):
            raise ValueError(f"kinks must be strictly increasing, got {kinks_a}")
        slopes = np.diff(values_a) / np.diff(kinks_a) if kinks_a.size >= 2 else np.array([])
        return cls(kinks_a, values_a[:-1], slopes)

    @classmethod
    def constant(cls, value: float) -> PiecewiseLinear:
        """The constant function ``value`` (one piece)."""
        return cls(np.array([0.0, 1.0]), np.array([float(value)]), np.array([0.0]))

    @classmethod
    def identity(cls) -> PiecewiseLinear:
        """The function ``s`` (one piece)."""
        return cls(np.array([0.0, 1.0]), np.array([0.0]), np.array([1.0]))

    # ----------------------------------------------------------------------------- queries
    @property
    def num_raw_pieces(self) -> int:
        """Number of stored pieces (before canonical merging)."""
        return int(self.slopes.size)

    @property
    def num_pieces(self) -> int:
        """Pieces counted the paper's way: neighbours with equal slope and no jump are one piece."""
        return self.canonical().num_raw_pieces

    @property
    def right_limits(self) -> np.ndarray:
        """``[n]`` limit of each piece at its right end, ``f(x_{i+1}^-)``."""
        return self.left_values + self.slopes * np.diff(self.breaks)

    def __call__(self, states: Any) -> Any:
        """Evaluate at ``states`` (numpy array, torch tensor or float); right-continuous.

        States outside [0, 1) are evaluated by extending the first/last piece linearly (useful
        for predictions of a learned model); the exact MDP never leaves [0, 1).
        """
        if isinstance(states, torch.Tensor):
            breaks, values, slopes = (
                torch.tensor(a, dtype=states.dtype, device=states.device)
                for a in (self.breaks, self.left_values, self.slopes)
            )
            index = torch.searchsorted(breaks, states.contiguous(), right=True) - 1
            index = index.clamp(0, self.num_raw_pieces - 1)
            return values[index] + slopes[index] * (states - breaks[index])
        array = np.asarray(states, dtype=np.float64)
        result = _evaluate_numpy(self.breaks, self.left_values, self.slopes, array)
        return result if array.ndim else float(result)

    def left_limit(self, states: Any) -> np.ndarray:
        """Evaluate ``f(s^-)`` (left-continuous version; at ``s = 0`` the first piece)."""
        array = np.asarray(states, dtype=np.float64)
        index = np.clip(
            np.searchsorted(self.breaks, array, side="left") - 1, 0, self.slopes.size - 1
        )
        return self.left_values[index] + self.slopes[index] * (array - self.breaks[index])

    def integral(self) -> float:
        """Exact ``E_{s ~ U(0, 1)}[f(s)] = int_0^1 f(s) ds`` (eta under the paper's mu)."""
        lengths = np.diff(self.breaks)
        return float(np.sum(self.left_values * lengths + 0.5 * self.slopes * lengths**2))

    def __repr__(self) -> str:
        return f"PiecewiseLinear(num_raw_pieces={self.num_raw_pieces})"

    # ----------------------------------------------------------------------------- algebra
    def __add__(self, other: PiecewiseLinear | float) -> PiecewiseLinear:
        if not isinstance(other, PiecewiseLinear):
            return PiecewiseLinear._trusted(
                self.breaks, self.left_values + float(other), self.slopes
            )
        breaks = np.union1d(self.breaks, other.breaks)
        mine, theirs = self._values_on(breaks), other._values_on(breaks)
        return PiecewiseLinear._trusted(
            breaks, mine[0] + theirs[0], mine[1] + theirs[1]
        ).canonical()

    __radd__ = __add__

    def __mul__(self, scale: float) -> PiecewiseLinear:
        scale = float(scale)
        if not np.isfinite(scale):
            raise ValueError(f"scale must be finite, got {scale}")
        if scale == 0.0:
            return PiecewiseLinear.constant(0.0)
        return PiecewiseLinear._trusted(self.breaks, self.left_values * scale, self.slopes * scale)

    __rmul__ = __mul__

    def __neg__(self) -> PiecewiseLinear:
        return self * -1.0

    def __sub__(self, other: PiecewiseLinear | float) -> PiecewiseLinear:
        return self + (-other)

    def _piece_index(self, points: np.ndarray) -> np.ndarray:
        return np.clip(
            np.searchsorted(self.breaks, points, side="right") - 1, 0, self.slopes.size - 1
        )

    def _values_on(
        self, breaks: np.ndarray, index: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Left values and slopes on a refinement ``breaks`` of this function's breakpoints."""
        if index is None:
            index = self._piece_index(breaks[:-1])
        left = self.left_values[index] + self.slopes[index] * (breaks[:-1] - self.breaks[index])
        return left, self.slopes[index]

    def compose(self, inner: PiecewiseLinear) -> PiecewiseLinear:
        """``s -> self(inner(s))`` for a piecewise-linear ``inner`` mapping [0, 1) into [0, 1).

        This is the backup step of `sec:random_mdp` (compose the value with the dynamics). It is
        exact except at the finitely many points where a *decreasing* piece of ``inner`` hits a
        jump of ``self``: there the result takes ``self``'s left limit (our pieces are closed on
        the left, the preimage of a left-closed piece under a decreasing map is right-closed).
        Integrals, returns and piece counts are unaffected (a measure-zero set).
        """
        return compose(self, inner)

    def canonical(
        self, min_length: float = MIN_PIECE_LENGTH, rtol: float = MERGE_RTOL
    ) -> PiecewiseLinear:
        """Merge neighbours with equal slope and no jump; drop pieces shorter than ``min_length``.

        A short piece joins the neighbour it continues (the right one if it jumps at its left
        end), so the value at each kept break stays right-continuous (`_drop_short_pieces`).
        Two neighbours merge when ``|slope_i - slope_{i+1}| <= rtol * max(1, |slope|)`` and
        ``|f(x_{i+1}^-) - f(x_{i+1})| <= rtol * max(1, |f(x_{i+1})|)`` (the paper's counting:
        "deduplicate consecutive pieces with the same slope, then count the kinks").
        """
        breaks, left_values, slopes = _drop_short_pieces(
            self.breaks, self.left_values, self.slopes, min_length, rtol
        )
        if slopes.size > 1:
            right = left_values[:-1] + slopes[:-1] * np.diff(breaks)[:-1]
            same_slope = np.abs(slopes[:-1] - slopes[1:]) <= rtol * np.maximum(
                1.0, np.maximum(np.abs(slopes[:-1]), np.abs(slopes[1:]))
            )
            no_jump = np.abs(right - left_values[1:]) <= rtol * np.maximum(1.0, np.abs(right))
            starts = np.concatenate(([True], ~(same_slope & no_jump)))
            if not starts.all():
                left_values, slopes = left_values[starts], slopes[starts]
                breaks = np.concatenate((breaks[:-1][starts], [1.0]))
        if breaks is self.breaks:
            return self
        return PiecewiseLinear._trusted(breaks, left_values, slopes)

    def equals(self, other: PiecewiseLinear, atol: float = 1e-9) -> bool:
        """True when both functions agree (within ``atol``) at every breakpoint of either."""
        breaks = np.union1d(self.breaks, other.breaks)
        points = np.concatenate((breaks[:-1], 0.5 * (breaks[:-1] + breaks[1:])))
        return bool(np.allclose(self(points), other(points), rtol=0.0, atol=atol))


def _drop_short_pieces(
    breaks: np.ndarray,
    left_values: np.ndarray,
    slopes: np.ndarray,
    min_length: float,
    rtol: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Absorb pieces shorter than ``min_length`` into a neighbour, keeping values at breaks.

    A short piece joins its left neighbour when it continues it (no jump at its left end, up to
    ``rtol``), else its right neighbour, which then starts at the short piece's left break: that
    break keeps its right-continuous value (exact when the piece continues its right neighbour;
    a spike jumping on both sides collapses to zero length). In a run of short pieces, those
    before the first jump join the left neighbour and the rest the right one; leading short
    pieces join the first long piece, trailing ones the last.
    """
    lengths = np.diff(breaks)
    keep = lengths >= min_length
    if keep.all() or slopes.size == 1:
        return breaks, left_values, slopes
    if not keep.any():  # every piece is short: the first one becomes the whole function
        keep[0] = True
    right_limits = left_values + slopes * lengths
    jump = np.ones(slopes.size, dtype=bool)  # jump[j]: f jumps at breaks[j] (none left of 0)
    jump[1:] = np.abs(left_values[1:] - right_limits[:-1]) > rtol * np.maximum(
        1.0, np.abs(right_limits[:-1])
    )
    # each kept piece starts at the first jump (or long piece) from the start of the run of
    # short pieces before it: earlier short pieces continue the previous kept piece
    marks = np.where(keep | jump, np.arange(slopes.size), slopes.size)
    first_mark = np.minimum.accumulate(marks[::-1])[::-1]
    kept = np.flatnonzero(keep)
    run_start = np.concatenate(([0], kept[:-1] + 1))
    new_starts = breaks[first_mark[run_start]]
    new_slopes = slopes[kept]
    new_values = left_values[kept] - new_slopes * (breaks[kept] - new_starts)
    return np.append(new_starts, 1.0), new_values, new_slopes


def compose(outer: PiecewiseLinear, inner: PiecewiseLinear) -> PiecewiseLinear:
    """``outer(inner(s))``: pull ``outer``'s breakpoints back through each piece of ``inner``.

    Vectorised over all pieces: for inner piece ``j`` (``y_j + alpha_j (s - d_j)``) every outer
    breakpoint strictly inside its image is mapped back to ``d_j + (x_k - y_j) / alpha_j``.
    """
    d, y, alpha = inner.breaks, inner.left_values, inner.slopes
    x, w, c = outer.breaks, outer.left_values, outer.slopes
    num_inner, num_outer = alpha.size, c.size
    z = inner.right_limits
    low, high = np.minimum(y, z), np.maximum(y, z)
    interior = x[1:-1]
    first = np.searchsorted(interior, low, side="right")
    last = np.searchsorted(interior, high, side="left")
    counts = np.maximum(last - first, 0)
    counts[alpha == 0.0] = 0
    total = int(counts.sum())
    offsets = np.cumsum(counts) - counts

    # outer piece used on the first sub-piece of each inner piece
    increasing, decreasing = alpha > 0, alpha < 0
    head = np.where(
        decreasing,
        np.searchsorted(x, y, side="left") - 1,
        np.searchsorted(x, y, side="right") - 1,
    ).clip(0, num_outer - 1)
    head_values = w[head] + c[head] * (y - x[head])

    owner = np.repeat(np.arange(num_inner), counts)
    local = np.arange(total) - offsets[owner]
    k = np.where(increasing[owner], first[owner] + local, last[owner] - 1 - local)
    cross = d[owner] + (interior[k] - y[owner]) / alpha[owner]
    sub_outer = np.where(increasing[owner], k + 1, k)
    sub_values = np.where(increasing[owner], w[k + 1], w[k] + c[k] * (interior[k] - x[k]))

    size = num_inner + total
    head_pos = offsets + np.arange(num_inner)
    sub_pos = head_pos[owner] + 1 + local
    new_breaks = np.empty(size + 1)
    new_values = np.empty(size)
    new_slopes = np.empty(size)
    new_breaks[head_pos] = d[:-1]
    new_breaks[sub_pos] = cross
    new_breaks[-1] = 1.0
    new_values[head_pos] = head_values
    new_values[sub_pos] = sub_values
    new_slopes[head_pos] = c[head] * alpha
    new_slopes[sub_pos] = c[sub_outer] * alpha[owner]
    # rounding can push a pulled-back breakpoint onto its neighbour: order is guaranteed by
    # construction, so only exact ties need removing before validation
    new_breaks[1:-1] = np.maximum.accumulate(new_breaks[1:-1])
    keep = np.concatenate(([True], np.diff(new_breaks[:-1]) > 0)) & (new_breaks[:-1] < 1.0)
    return PiecewiseLinear._trusted(
        np.concatenate((new_breaks[:-1][keep], [1.0])), new_values[keep], new_slopes[keep]
    ).canonical()


@dataclass(frozen=True, eq=False)
class PiecewiseConstant:
    """An integer-valued piecewise-constant function on [0, 1) (a deterministic policy).

    Args:
        breaks: ``[n + 1]`` strictly increasing, from 0 to 1.
        values: ``[n]`` integer value (action) on each half-open piece.
    """

    breaks: np.ndarray
    values: np.ndarray

    def __post_init__(self) -> None:
        breaks = _as_float_array("breaks", self.breaks)
        values = np.asarray(self.values)
        if values.ndim != 1 or not np.issubdtype(values.dtype, np.integer):
            raise ValueError(
                f"values must be a 1-D integer array, got {values.dtype} {values.shape}"
            )
        if breaks.size != values.size + 1:
            raise ValueError(
                f"{values.size} pieces need {values.size + 1} breaks, got {breaks.size}"
            )
        if breaks[0] != 0.0 or breaks[-1] != 1.0 or np.any(np.diff(breaks) <= 0):
            raise ValueError("breaks must increase strictly from 0 to 1")
        breaks.setflags(write=False)
        values = values.astype(np.int64)
        values.setflags(write=False)
        object.__setattr__(self, "breaks", breaks)
        object.__setattr__(self, "values", values)

    @classmethod
    def constant(cls, value: int) -> PiecewiseConstant:
        """The constant policy ``value``."""
        return cls(np.array([0.0, 1.0]), np.array([int(value)]))

    @classmethod
    def from_function(cls, breaks: Sequence[float], values: Sequence[int]) -> PiecewiseConstant:
        """Build from breaks and per-piece values, merging equal neighbours."""
        return cls(np.asarray(breaks, dtype=np.float64), np.asarray(values)).canonical()

    @property
    def num_pieces(self) -> int:
        """Number of maximal intervals on which the value is constant."""
        return int(1 + np.count_nonzero(self.values[1:] != self.values[:-1]))

    def canonical(self, min_length: float = MIN_PIECE_LENGTH) -> PiecewiseConstant:
        """Absorb pieces shorter than ``min_length`` and merge neighbours with equal values."""
        breaks, values, _ = _drop_short_pieces(
            self.breaks, self.values.astype(np.float64), np.zeros(self.values.size), min_length, 0.0
        )
        values = values.astype(np.int64)
        starts = np.concatenate(([True], values[1:] != values[:-1]))
        if starts.all() and breaks is self.breaks:
            return self
        return PiecewiseConstant(np.concatenate((breaks[:-1][starts], [1.0])), values[starts])

    def __call__(self, states: Any) -> Any:
        """Evaluate at ``states`` (numpy array or torch tensor); returns integer actions."""
        if isinstance(states, torch.Tensor):
            breaks = torch.tensor(self.breaks, dtype=states.dtype, device=states.device)
            values = torch.tensor(self.values, device=states.device)
            index = torch.searchsorted(breaks, states.contiguous(), right=True) - 1
            return values[index.clamp(0, self.values.size - 1)]
        array = np.asarray(states, dtype=np.float64)
        index = np.clip(
            np.searchsorted(self.breaks, array, side="right") - 1, 0, self.values.size - 1
        )
        return self.values[index]

    def __repr__(self) -> str:
        return f"PiecewiseConstant(num_pieces={self.num_pieces})"


def pointwise_max(
    functions: Sequence[PiecewiseLinear],
) -> tuple[PiecewiseLinear, PiecewiseConstant]:
    """``max_a f_a(s)`` and its argmax (ties go to the lowest index), e.g. ``V = max_a Q(., a)``.

    Crossing points of the running maximum and the next function are inserted exactly, so the
    maximum is again piecewise linear (`sec:random_mdp`: "point-wise maximum").
    """
    if len(functions) == 0:
        raise ValueError("pointwise_max needs at least one function")
    best = functions[0]
    labels = np.zeros(best.num_raw_pieces, dtype=np.int64)
    for action, candidate in enumerate(functions[1:], start=1):  # loop over actions only
        best, labels = _max_pair(best, labels, candidate, action)
    policy = PiecewiseConstant(best.breaks, labels).canonical()
    return best.canonical(), policy


def _max_pair(
    best: PiecewiseLinear, labels: np.ndarray, candidate: PiecewiseLinear, action: int
) -> tuple[PiecewiseLinear, np.ndarray]:
    """Pointwise max of the running maximum (with labels) and one more function."""
    union = np.union1d(best.breaks, candidate.breaks)
    best_index = best._piece_index(union[:-1])
    best_left, best_slope = best._values_on(union, best_index)
    cand_left, cand_slope = candidate._values_on(union)
    lengths = np.diff(union)
    gap_left = cand_left - best_left
    gap_right = gap_left + (cand_slope - best_slope) * lengths
    crosses = gap_left * gap_right < 0
    # split every union piece where the two lines cross; both halves keep their lines
    crossing = np.where(
        crosses, union[:-1] + gap_left / np.where(crosses, gap_left - gap_right, 1.0) * lengths, 0.0
    )
    crosses &= (crossing > union[:-1]) & (crossing < union[1:])
    piece = np.repeat(np.arange(lengths.size), 1 + crosses)
    second = np.zeros(piece.size, dtype=bool)
    second[1:] = piece[1:] == piece[:-1]
    starts = np.where(second, crossing[piece], union[:-1][piece])
    shift = starts - union[:-1][piece]
    best_start = best_left[piece] + best_slope[piece] * shift
    cand_start = cand_left[piece] + cand_slope[piece] * shift
    half = 0.5 * (np.append(starts[1:], 1.0) - starts)
    best_mid = best_start + best_slope[piece] * half
    cand_mid = cand_start + cand_slope[piece] * half
    scale = np.maximum(1.0, np.maximum(np.abs(best_mid), np.abs(cand_mid)))
    take = cand_mid > best_mid + MERGE_RTOL * scale  # ties keep the lower action
    refined_labels = np.where(take, action, labels[best_index[piece]])
    result = PiecewiseLinear._trusted(
        np.append(starts, 1.0),
        np.where(take, cand_start, best_start),
        np.where(take, cand_slope[piece], best_slope[piece]),
    )
    return result, refined_labels


def select_by_policy(
    policy: PiecewiseConstant, functions: Sequence[PiecewiseLinear]
) -> PiecewiseLinear:
    """``s -> functions[policy(s)](s)``, e.g. ``r_pi`` or ``f_pi`` for a piecewise-constant pi."""
    breaks = policy.breaks
    for function in functions:
        breaks = np.union1d(breaks, function.breaks)
    actions = policy(breaks[:-1])
    if actions.min() < 0 or actions.max() >= len(functions):
        raise ValueError(
            f"policy takes actions in [{actions.min()}, {actions.max()}], but only "
            f"{len(functions)} actions exist"
        )
    values = np.stack([f._values_on(breaks)[0] for f in functions])
    slopes = np.stack([f._values_on(breaks)[1] for f in functions])
    pieces = np.arange(breaks.size - 1)
    return PiecewiseLinear._trusted(
        breaks, values[actions, pieces], slopes[actions, pieces]
    ).canonical()
