"""PiecewiseLinear algebra against dense evaluation, including exactly at the jumps."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from boots_trl.piecewise import (
    PiecewiseConstant,
    PiecewiseLinear,
    pointwise_max,
    select_by_policy,
)
from boots_trl.piecewise.functions import MIN_PIECE_LENGTH

TOL = 1e-9
GRID = (np.arange(4001) + 0.5) / 4001  # cell midpoints: away from most breaks


@st.composite
def piecewise_linear(draw: st.DrawFn, max_pieces: int = 7, continuous: bool | None = None):
    """A random PL function on [0, 1), with jumps unless ``continuous``."""
    n = draw(st.integers(1, max_pieces))
    inner = draw(
        st.lists(st.floats(0.01, 0.99), min_size=n - 1, max_size=n - 1, unique=True).map(sorted)
    )
    breaks = np.array([0.0, *inner, 1.0])
    if np.any(np.diff(breaks) < 1e-3):
        breaks = np.linspace(0.0, 1.0, n + 1)
    slopes = np.array(draw(st.lists(st.floats(-4, 4), min_size=n, max_size=n)))
    if continuous is None:
        continuous = draw(st.booleans())
    if continuous:
        start = draw(st.floats(-2, 2))
        values = start + np.concatenate(([0.0], np.cumsum(slopes * np.diff(breaks))[:-1]))
    else:
        values = np.array(draw(st.lists(st.floats(-2, 2), min_size=n, max_size=n)))
    return PiecewiseLinear(breaks, values, slopes)


@st.composite
def unit_map(draw: st.DrawFn, max_pieces: int = 5):
    """A random PL map of [0, 1) into [0, 1): increasing, decreasing and constant pieces."""
    n = draw(st.integers(1, max_pieces))
    breaks = np.linspace(0.0, 1.0, n + 1)
    if n > 1:
        jitter = draw(st.lists(st.floats(-0.3, 0.3), min_size=n - 1, max_size=n - 1))
        breaks[1:-1] += np.array(jitter) / n
    ends = np.array(draw(st.lists(st.floats(0.0, 0.999), min_size=2 * n, max_size=2 * n)))
    left, right = ends[:n], ends[n:]
    flat = np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    right = np.where(flat, left, right)
    slopes = (right - left) / np.diff(breaks)
    return PiecewiseLinear(breaks, left, slopes)


def check_points(*functions: PiecewiseLinear) -> np.ndarray:
    """Dense grid plus every breakpoint of the given functions (the jumps themselves)."""
    breaks = np.concatenate([f.breaks[:-1] for f in functions])
    return np.unique(np.concatenate((GRID, breaks)))


def right_value_at(function: PiecewiseLinear, points: np.ndarray) -> np.ndarray:
    """Reference evaluation written independently: the piece whose left end is <= s."""
    out = np.empty_like(points)
    for i, s in enumerate(points):  # plain loop on purpose: independent of the implementation
        j = max(k for k in range(function.num_raw_pieces) if function.breaks[k] <= s)
        out[i] = function.left_values[j] + function.slopes[j] * (s - function.breaks[j])
    return out


@settings(max_examples=60, deadline=None)
@given(piecewise_linear())
def test_evaluation_is_right_continuous_and_matches_reference(f):
    points = check_points(f)
    np.testing.assert_allclose(f(points), right_value_at(f, points), atol=1e-12)
    np.testing.assert_allclose(f(f.breaks[:-1]), f.left_values, atol=1e-12)
    as_torch = f(torch.as_tensor(points, dtype=torch.float64)).numpy()
    np.testing.assert_allclose(as_torch, f(points), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(piecewise_linear(), piecewise_linear(), st.floats(-3, 3))
def test_add_scale_subtract_against_dense(f, g, scale):
    points = check_points(f, g)
    np.testing.assert_allclose((f + g)(points), f(points) + g(points), atol=TOL)
    np.testing.assert_allclose((f * scale)(points), scale * f(points), atol=TOL)
    np.testing.assert_allclose((f - g)(points), f(points) - g(points), atol=TOL)
    np.testing.assert_allclose((f + 1.5)(points), f(points) + 1.5, atol=TOL)


@settings(max_examples=60, deadline=None)
@given(st.lists(piecewise_linear(), min_size=1, max_size=4))
def test_pointwise_max_and_argmax_against_dense(functions):
    best, policy = pointwise_max(functions)
    points = check_points(best, *functions)
    stacked = np.stack([f(points) for f in functions])
    np.testing.assert_allclose(best(points), stacked.max(0), atol=TOL)
    chosen = stacked[policy(points), np.arange(points.size)]
    # the argmax is exact up to ties (and at isolated crossing points, where both are equal)
    np.testing.assert_allclose(chosen, stacked.max(0), atol=1e-7)


@settings(max_examples=80, deadline=None)
@given(piecewise_linear(max_pieces=6), unit_map())
def test_compose_against_dense_with_jump_convention(outer, inner):
    composed = outer.compose(inner)
    points = check_points(composed, inner)
    images = inner(points)
    # snap images that land on an outer break (up to rounding) onto it, then apply the
    # documented convention: right value where inner is non-decreasing, left limit where not
    above = np.clip(np.searchsorted(outer.breaks, images), 0, outer.breaks.size - 1)
    below = np.clip(above - 1, 0, outer.breaks.size - 1)
    nearest = np.where(
        np.abs(outer.breaks[above] - images) < np.abs(outer.breaks[below] - images), above, below
    )
    snapped = np.where(
        np.abs(outer.breaks[nearest] - images) < 1e-11, outer.breaks[nearest], images
    )
    decreasing = inner.slopes[inner._piece_index(points)] < 0
    expected = np.where(decreasing, outer.left_limit(snapped), outer(snapped))
    np.testing.assert_allclose(composed(points), expected, atol=1e-8)


@settings(max_examples=60, deadline=None)
@given(piecewise_linear())
def test_integral_is_exact(f):
    # independent reference: trapezoid per piece from the value at the left and the left limit
    right_limits = f.left_limit(f.breaks[1:])
    reference = np.sum(0.5 * (f(f.breaks[:-1]) + right_limits) * np.diff(f.breaks))
    assert f.integral() == pytest.approx(reference, abs=1e-12)
    fine = (np.arange(200_000) + 0.5) / 200_000
    assert f.integral() == pytest.approx(f(fine).mean(), abs=1e-3)


@settings(max_examples=60, deadline=None)
@given(piecewise_linear(max_pieces=6, continuous=False), st.data())
def test_piece_count_merges_only_equal_lines(f, data):
    # make neighbours genuinely different (slope or jump), then split pieces without change
    slopes = f.slopes + np.arange(f.num_raw_pieces) * 0.5  # distinct neighbouring slopes
    distinct = PiecewiseLinear(f.breaks, f.left_values, slopes)
    cuts = data.draw(st.lists(st.floats(0.001, 0.999), max_size=10))
    refined_breaks = np.union1d(distinct.breaks, cuts)
    refined = PiecewiseLinear(refined_breaks, *distinct._values_on(refined_breaks))
    assert refined.num_raw_pieces >= distinct.num_raw_pieces
    assert refined.num_pieces == distinct.num_raw_pieces
    assert refined.canonical().equals(distinct)


def nudge(point: float, ulps: int) -> float:
    """``point`` moved by ``ulps`` units in the last place (right if positive)."""
    for _ in range(abs(ulps)):
        point = float(np.nextafter(point, np.inf if ulps > 0 else -np.inf))
    return point


def refine(function: PiecewiseLinear, cuts) -> PiecewiseLinear:
    """The same function with extra breaks at ``cuts`` (no change of value anywhere)."""
    breaks = np.union1d(function.breaks, cuts)
    return PiecewiseLinear(breaks, *function._values_on(breaks))


def test_canonical_keeps_the_value_at_a_jump_cut_one_ulp_to_its_right():
    # found: the piece [1/2, 1/2 + 1 ulp) was absorbed into its LEFT neighbour, so f(1/2)
    # became the left piece's 0.5 instead of 3 (the piece continues its right neighbour)
    f = PiecewiseLinear([0, 0.5, 1], [0.0, 3.0], [1.0, -1.0])
    refined = refine(f, [nudge(0.5, 1)])
    assert refined.num_raw_pieces == 3 and np.diff(refined.breaks)[1] < MIN_PIECE_LENGTH
    canonical = refined.canonical()
    assert canonical.num_raw_pieces == 2
    assert canonical(0.5) == pytest.approx(3.0, abs=1e-15)
    assert canonical(nudge(0.5, -1)) == pytest.approx(0.5, abs=1e-15)
    assert canonical.equals(f, atol=1e-15)


def test_pointwise_max_at_a_crossing_next_to_a_jump():
    # found: g jumps from 1 to 0 at 1/8 and crosses the constant f = 2e-16 just after, so the
    # max has a piece [1/8, 1/8 + 2e-16) that was absorbed into g's 1 on the left: max(1/8)
    # returned 1, the true max(f(1/8), g(1/8)) = max(2e-16, 0) = 2e-16 (g is right-continuous)
    f = PiecewiseLinear([0, 0.25, 1], [2e-16, 2e-16], [0.0, 0.0])
    g = PiecewiseLinear([0, 0.125, 1], [1.0, 0.0], [0.0, 1.0])
    assert g(0.125) == 0.0
    best, policy = pointwise_max([f, g])
    assert best(0.125) == pytest.approx(2e-16, abs=1e-15)
    assert best(nudge(0.125, -1)) == 1.0
    chosen = [f, g][int(policy(np.array([0.125]))[0])]
    assert chosen(0.125) == pytest.approx(2e-16, abs=1e-15)
    points = check_points(best, f, g)
    np.testing.assert_allclose(best(points), np.maximum(f(points), g(points)), atol=1e-15)


def test_short_spike_jumping_on_both_sides_collapses_to_the_right_neighbour():
    # neither neighbour continues the piece [1/2, 1/2 + 1 ulp): its left break takes the
    # right neighbour's value (the right-continuous value once the piece has zero length)
    spike = PiecewiseLinear([0, 0.5, nudge(0.5, 1), 1], [0.0, 5.0, 1.0], [0.0, 0.0, 0.0])
    canonical = spike.canonical()
    assert canonical.breaks.tolist() == [0.0, 0.5, 1.0]
    assert canonical(np.array([nudge(0.5, -1), 0.5, 0.75])).tolist() == [0.0, 1.0, 1.0]


def test_piecewise_constant_cut_one_ulp_right_of_a_change_keeps_its_value():
    policy = PiecewiseConstant(np.array([0, 0.5, nudge(0.5, 1), 1]), np.array([0, 1, 1]))
    canonical = policy.canonical()
    assert canonical.breaks.tolist() == [0.0, 0.5, 1.0] and canonical.values.tolist() == [0, 1]
    left = PiecewiseConstant(np.array([0, nudge(0.5, -1), 0.5, 1]), np.array([0, 0, 1]))
    assert left.canonical().breaks.tolist() == [0.0, 0.5, 1.0]


@settings(max_examples=80, deadline=None)
@given(
    piecewise_linear(),
    st.lists(st.tuples(st.integers(0, 7), st.integers(-3, 3).filter(bool)), min_size=1, max_size=6),
)
def test_canonical_agrees_with_cuts_a_few_ulps_from_breaks(f, nudges):
    # cuts 1-3 ulps either side of a break (0 and 1 included) make runs of short pieces next to
    # the jumps; canonical() must drop them without changing a value, at the breaks included
    cuts = [nudge(f.breaks[i % f.breaks.size], k) for i, k in nudges]
    cuts = [c for c in cuts if 0.0 < c < 1.0]
    refined = refine(f, cuts)
    canonical = refined.canonical()
    assert canonical.num_raw_pieces == f.canonical().num_raw_pieces
    points = np.union1d(check_points(f, refined), cuts)
    np.testing.assert_allclose(canonical(points), f(points), rtol=0.0, atol=TOL)
    np.testing.assert_allclose(canonical(points), right_value_at(f, points), rtol=0.0, atol=TOL)


def test_piece_count_of_continuous_equal_slope_and_jumps():
    # |s - 1/2| has 2 pieces; a jump with equal slope still counts as a new piece
    v = PiecewiseLinear.from_lines([0, 0.25, 0.5, 0.75, 1], [-1, -1, 1, 1], [0.5, 0.5, -0.5, -0.5])
    assert v.num_raw_pieces == 4 and v.num_pieces == 2
    saw = PiecewiseLinear.from_lines([0, 0.5, 1], [2, 2], [0, -1])  # 2s mod 1
    assert saw.num_pieces == 2


def test_select_by_policy_against_dense():
    f0 = PiecewiseLinear.from_lines([0, 0.5, 1], [2, 2], [0, -1])
    f1 = PiecewiseLinear.from_points([0, 0.3, 1], [0.9, 0.1, 0.5])
    policy = PiecewiseConstant(np.array([0, 0.2, 0.6, 1]), np.array([1, 0, 1]))
    selected = select_by_policy(policy, [f0, f1])
    points = check_points(selected, f0, f1)
    expected = np.where(policy(points) == 0, f0(points), f1(points))
    np.testing.assert_allclose(selected(points), expected, atol=1e-12)
    with pytest.raises(ValueError, match="only 1 actions exist"):
        select_by_policy(policy, [f0])


def test_piecewise_constant_counts_and_evaluates():
    policy = PiecewiseConstant.from_function([0, 0.1, 0.2, 0.5, 1], [0, 0, 1, 0])
    assert policy.num_pieces == 3 and policy.values.tolist() == [0, 1, 0]
    assert policy(np.array([0.0, 0.1, 0.19, 0.2, 0.5, 0.99])).tolist() == [0, 0, 0, 1, 0, 0]
    assert policy(torch.tensor([0.1, 0.3], dtype=torch.float64)).tolist() == [0, 1]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"breaks": [0, 0.6, 0.4, 1], "left_values": [0, 0, 0], "slopes": [0, 0, 0]},
            "strictly increasing",
        ),
        ({"breaks": [0.1, 1], "left_values": [0], "slopes": [0]}, "start at 0 and end at 1"),
        ({"breaks": [0, 0.9], "left_values": [0], "slopes": [0]}, "start at 0 and end at 1"),
        ({"breaks": [0, 0.5, 1], "left_values": [0], "slopes": [0, 1]}, "2 pieces need"),
        ({"breaks": [0, 1], "left_values": [np.nan], "slopes": [0]}, "finite"),
    ],
)
def test_invalid_functions_raise_named_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PiecewiseLinear(**{k: np.asarray(v, dtype=float) for k, v in kwargs.items()})
