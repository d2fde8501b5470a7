"""Statistics for few-seed RL results: two bootstraps, named for what they resample.

Scores come as one array per *stratum* (a trained run: one seed of one env), each holding one
value per *unit* (an evaluation episode from a seeded start state).

- **Start-state interval** (:func:`stratified_bootstrap`): resamples the start states with
  replacement inside every run and keeps every run fixed. A paired comparison (BOOTS against
  its own policy from the same start states) resamples the *pairs*, so both arms move together.
  It says how much a number depends on which start states were drawn *for these trained
  agents*; it cannot see how a fresh training seed would come out.
- **Run-level interval** (:func:`run_bootstrap`): rliable's ``StratifiedBootstrap`` (Agarwal
  et al., NeurIPS 2021) on one task: resamples the *runs* with replacement, each run's score
  the mean over its start states. It sees seed variance; it needs at least
  :data:`MIN_RUNS_FOR_RUN_INTERVAL` runs to mean anything. ``tests/test_stats.py`` checks it
  against ``rliable.library.get_interval_estimates``.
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
    """``(treated - control) / |control|``: the ratio of means (`fig:oracle-planning-gain`).

    Meaningless when ``control`` is within noise of zero: see :func:`gain_is_defined`."""
    return (treated - control) / max(abs(control), 1e-8)


def gain_is_defined(control: Strata, **kwargs) -> bool:
    """Whether a relative gain over ``control`` means anything: the start-state interval of
    ``control``'s mean excludes zero (else the denominator is within noise of zero, and
    ``-3500% [-482826%, -340%]`` is what a ratio prints)."""
    estimate = mean_estimate(control, **kwargs)
    if estimate.n < 2:
        return estimate.value != 0.0
    return estimate.low > 0.0 or estimate.high < 0.0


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


MIN_RUNS_FOR_RUN_INTERVAL = 3  # below this a run-level interval is not reported


def run_means(strata: Strata) -> np.ndarray:
    """Each run's mean over its units: ``[num_runs]``."""
    return np.asarray([np.mean(np.asarray(s, dtype=np.float64)) for s in strata])


def run_bootstrap(
    arms: Sequence[Sequence[float]],
    statistic: Statistic,
    *,
    reps: int = 2000,
    level: float = 0.95,
    seed: int = 0,
) -> Estimate:
    """``statistic`` over runs with rliable's run-level percentile-bootstrap CI (one task).

    ``arms``: one score per run for each arm (``[num_runs]`` each; paired arms share the run
    index). Each replicate draws ``num_runs`` run indices with replacement, the same for every
    arm; ``statistic(*arms)`` gets ``[R, num_runs]`` arrays and returns ``[R]``.
    """
    values = [np.asarray(a, dtype=np.float64) for a in arms]
    if not values or values[0].size < 1:
        raise ValueError("run_bootstrap needs at least one arm with one run")
    n = values[0].size
    if any(v.shape != (n,) for v in values):
        raise ValueError(
            f"paired arms need one score per run each, got {[v.shape for v in values]}"
        )
    rng = np.random.default_rng(seed)
    index = rng.integers(0, n, size=(reps, n))
    replicates = np.asarray(statistic(*(v[index] for v in values)))
    point = float(np.asarray(statistic(*(v[None, :] for v in values)))[0])
    tail = 100 * (1 - level) / 2
    low, high = np.percentile(replicates, [tail, 100 - tail])
    return Estimate(point, float(low), float(high), n, n)


def run_level_mean(strata: Strata, **kwargs) -> dict[str, object]:
    """Each run's mean return and (with >= :data:`MIN_RUNS_FOR_RUN_INTERVAL` runs) the
    run-level CI of their mean (rliable's bootstrap over runs, one task)."""
    means = run_means(strata)
    out: dict = {"seed_returns": [float(x) for x in means]}
    if means.size >= MIN_RUNS_FOR_RUN_INTERVAL:
        over_runs = run_bootstrap([means], lambda a: a.mean(-1), **kwargs)
        out["run_return_low"], out["run_return_high"] = over_runs.low, over_runs.high
    return out


def run_level_paired(treated: Strata, control: Strata, **kwargs) -> dict[str, float | int]:
    """Seed-level readings of a paired comparison: each run's BOOTS - policy and relative
    gain, how many runs improved, and (with >= :data:`MIN_RUNS_FOR_RUN_INTERVAL` runs) the
    run-level CIs of the mean difference and of the ratio of means."""
    t, c = run_means(treated), run_means(control)
    out: dict = {
        "seed_differences": [float(x) for x in t - c],
        "seed_gains": [relative_gain(float(a), float(b)) for a, b in zip(t, c, strict=True)],
        "seeds_improved": int((t > c).sum()),
        "seeds": int(t.size),
    }
    if t.size < MIN_RUNS_FOR_RUN_INTERVAL:
        return out
    difference = run_bootstrap([t, c], lambda a, b: (a - b).mean(-1), **kwargs)
    out["run_difference_low"], out["run_difference_high"] = difference.low, difference.high
    if abs(float(c.mean())) > 0.0:
        gain = run_bootstrap(
            [t, c], lambda a, b: (a.mean(-1) - b.mean(-1)) / np.abs(b.mean(-1)), **kwargs
        )
        out["run_gain_low"], out["run_gain_high"] = gain.low, gain.high
    return out
