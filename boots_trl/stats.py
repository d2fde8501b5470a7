"""Statistics for few-seed RL results, as rliable (Agarwal et al., NeurIPS 2021) computes them.

Scores come as one array per *stratum* (a trained run: one seed of one env), each holding one
value per *unit* (an evaluation episode from a seeded start state). The stratified bootstrap
resamples units with replacement inside every stratum and keeps every stratum, as rliable's
``StratifiedBootstrap`` resamples runs inside every task. A paired comparison (BOOTS against
its own policy from the same start states) resamples the *pairs*, so both arms move together.

A CI from this bootstrap is conditional on the trained runs: it measures how much the numbers
depend on which start states were drawn, not how a fresh training seed would come out.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

Strata = Sequence[Sequence[float]]
Statistic = Callable[..., np.ndarray]  # arrays [R, N] (one per arm) -> [R]


@dataclass(frozen=True)
class Estimate:
    """A point estimate, its 95% (or ``level``) percentile-bootstrap CI, and its sample size."""

    value: float
    low: float
    high: float
    n: int  # units over all strata (seeds x starts)
    strata: int  # seeds

    def as_dict(self) -> dict:
        """Plain floats for a JSON data file."""
        return asdict(self)


def sample_std(values: Sequence[float]) -> float:
    """The sample standard deviation (ddof 1; NaN for fewer than two values)."""
    array = np.asarray(values, dtype=np.float64)
    return float(array.std(ddof=1)) if array.size > 1 else float("nan")


def interquartile_mean(values: np.ndarray, axis: int = -1) -> np.ndarray:
    """IQM: the mean of ``values`` along ``axis`` without its lowest and highest quarters.

    ``scipy.stats.trim_mean(values, 0.25)``, which rliable's IQM calls: ``int(0.25 n)`` values
    cut at each end (none for n < 4, so two seeds give the plain mean)."""
    array = np.sort(np.asarray(values, dtype=np.float64), axis=axis)
    n = array.shape[axis]
    cut = int(0.25 * n)
    return np.take(array, np.arange(cut, n - cut), axis=axis).mean(axis=axis)


def stratified_bootstrap(
    arms: Sequence[Strata],
    statistic: Statistic,
    *,
    reps: int = 2000,
    level: float = 0.95,
    seed: int = 0,
) -> Estimate:
    """``statistic`` of the pooled units of each arm with a percentile-bootstrap CI.

    ``arms``: one or more arms, each a list of strata of the same sizes across arms (arm ``a``
    stratum ``s`` unit ``j`` is paired with the other arms' ``s, j``). Each replicate draws the
    same unit indices for every arm inside each stratum; ``statistic(*arms)`` gets the pooled
    ``[R, N]`` arrays and returns ``[R]``.
    """
    if not arms or not arms[0]:
        raise ValueError("stratified_bootstrap needs at least one arm with one stratum")
    sizes = [len(stratum) for stratum in arms[0]]
    for arm in arms:
        if [len(stratum) for stratum in arm] != sizes:
            raise ValueError(
                f"paired arms need the same units per stratum, got {[len(s) for s in arm]} "
                f"and {sizes}"
            )
    if min(sizes) < 1:
        raise ValueError(f"every stratum needs at least one unit, got sizes {sizes}")
    rng = np.random.default_rng(seed)
    pooled = [np.concatenate([np.asarray(s, dtype=np.float64) for s in arm]) for arm in arms]
    offsets = np.cumsum([0, *sizes[:-1]])
    index = np.concatenate(
        [o + rng.integers(0, n, size=(reps, n)) for o, n in zip(offsets, sizes, strict=True)],
        axis=1,
    )  # [R, N]: per stratum, its own units drawn with replacement
    replicates = np.asarray(statistic(*(values[index] for values in pooled)))
    value = float(np.asarray(statistic(*(values[None, :] for values in pooled)))[0])
    tail = 100 * (1 - level) / 2
    low, high = np.percentile(replicates, [tail, 100 - tail])
    return Estimate(value, float(low), float(high), int(sum(sizes)), len(sizes))


def mean_estimate(strata: Strata, **kwargs) -> Estimate:
    """The mean over all units with its stratified-bootstrap CI."""
    return stratified_bootstrap([strata], lambda x: x.mean(-1), **kwargs)


def iqm_estimate(strata: Strata, **kwargs) -> Estimate:
    """The interquartile mean over all units with its stratified-bootstrap CI (rliable)."""
    return stratified_bootstrap([strata], interquartile_mean, **kwargs)


def paired_difference(treated: Strata, control: Strata, **kwargs) -> Estimate:
    """Mean of ``treated - control`` over paired units (BOOTS minus policy, same starts)."""
    return stratified_bootstrap([treated, control], lambda t, c: (t - c).mean(-1), **kwargs)


def relative_gain(treated: float, control: float) -> float:
    """``(treated - control) / |control|``: the ratio of means (`fig:oracle-planning-gain`)."""
    return (treated - control) / max(abs(control), 1e-8)


def paired_relative_gain(treated: Strata, control: Strata, **kwargs) -> Estimate:
    """``(mean treated - mean control) / |mean control|`` over paired units, with its CI."""

    def ratio(t: np.ndarray, c: np.ndarray) -> np.ndarray:
        control_mean = c.mean(-1)
        return (t.mean(-1) - control_mean) / np.maximum(np.abs(control_mean), 1e-8)

    return stratified_bootstrap([treated, control], ratio, **kwargs)


def probability_of_improvement(treated: Strata, control: Strata, **kwargs) -> Estimate:
    """P(treated > control) over paired units, ties counted half (rliable's, paired)."""

    def improved(t: np.ndarray, c: np.ndarray) -> np.ndarray:
        return ((t > c) + 0.5 * (t == c)).mean(-1)

    return stratified_bootstrap([treated, control], improved, **kwargs)
