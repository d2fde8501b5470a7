"""boots_trl.stats against plain references: IQM, the stratified bootstrap, paired estimates."""

from __future__ import annotations

import numpy as np
import pytest

from boots_trl import stats


def test_interquartile_mean_drops_a_quarter_at_each_end_like_scipys_trim_mean():
    rng = np.random.default_rng(0)
    for n in (1, 2, 3, 4, 5, 8, 10, 13):
        values = rng.normal(size=n)
        cut = int(0.25 * n)  # scipy.stats.trim_mean(values, 0.25), written out
        expected = np.sort(values)[cut : n - cut].mean()
        assert stats.interquartile_mean(values) == pytest.approx(expected)
    batch = rng.normal(size=(3, 8))
    np.testing.assert_allclose(
        stats.interquartile_mean(batch), [stats.interquartile_mean(row) for row in batch]
    )
    assert stats.interquartile_mean([0.0, 1.0, 2.0, 1000.0]) == pytest.approx(1.5)  # robust


def test_sample_std_is_ddof_one():
    assert stats.sample_std([1.0, 3.0]) == pytest.approx(np.sqrt(2.0))
    assert np.isnan(stats.sample_std([1.0]))


def test_stratified_bootstrap_resamples_within_each_stratum():
    # stratum 0 is all 0, stratum 1 all 10: every replicate keeps 2 + 3 units from each, so
    # the pooled mean is exactly 6 in every replicate, and the CI collapses onto it
    estimate = stats.mean_estimate([[0.0, 0.0], [10.0, 10.0, 10.0]], reps=500)
    assert (estimate.value, estimate.low, estimate.high) == (6.0, 6.0, 6.0)
    assert (estimate.n, estimate.strata) == (5, 2)


def test_bootstrap_percentile_ci_matches_a_plain_loop():
    values = [[1.0, 4.0, 2.0, 8.0, 5.0], [3.0, 9.0, 7.0]]
    got = stats.mean_estimate(values, reps=400, seed=7)
    rng = np.random.default_rng(7)
    draws = np.concatenate(
        [offset + rng.integers(0, n, size=(400, n)) for offset, n in ((0, 5), (5, 3))], axis=1
    )
    pooled = np.array(values[0] + values[1])
    means = [pooled[draws[r]].mean() for r in range(400)]
    assert got.value == pytest.approx(pooled.mean())
    assert got.low == pytest.approx(np.percentile(means, 2.5))
    assert got.high == pytest.approx(np.percentile(means, 97.5))


def test_paired_estimates_resample_the_pairs_together():
    control = [[100.0, 200.0, 300.0, 400.0]]
    treated = [[110.0, 210.0, 310.0, 410.0]]  # +10 from every start: no paired spread
    difference = stats.paired_difference(treated, control)
    assert (difference.value, difference.low, difference.high) == pytest.approx((10, 10, 10))
    gain = stats.paired_relative_gain(treated, control)
    assert gain.value == pytest.approx(10 / 250)  # ratio of means, not a mean of ratios
    assert gain.low < gain.value < gain.high  # the control's mean does vary across draws
    better = stats.probability_of_improvement(treated, control)
    assert (better.value, better.low, better.high) == (1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="same units per stratum"):
        stats.paired_difference([[1.0, 2.0]], [[1.0]])


def test_ratio_of_means_does_not_explode_on_one_near_zero_pair():
    control = [[1.0, 500.0, 480.0]]
    treated = [[30.0, 520.0, 470.0]]
    mean_of_ratios = np.mean(
        [(t - c) / abs(c) for t, c in zip(treated[0], control[0], strict=True)]
    )
    gain = stats.paired_relative_gain(treated, control)
    assert mean_of_ratios > 9.0 and gain.value == pytest.approx(39 / 981)


def test_paired_ci_covers_the_true_difference_about_95_percent_of_the_time():
    rng = np.random.default_rng(1)
    covered = 0
    trials = 200
    for trial in range(trials):
        base = rng.normal(1000.0, 300.0, size=(2, 20))  # start-to-start spread, shared
        effect = rng.normal(5.0, 10.0, size=(2, 20))  # true mean difference 5
        estimate = stats.paired_difference(
            (base + effect).tolist(), base.tolist(), reps=500, seed=trial
        )
        covered += estimate.low <= 5.0 <= estimate.high
    assert 0.88 <= covered / trials <= 0.99


def test_run_bootstrap_matches_rliables_stratified_bootstrap():
    """The run-level interval is rliable's: ``get_interval_estimates`` on the runs' scores
    (num_runs x 1 task), percentile method; the same CI up to bootstrap noise."""
    from rliable import library

    rng = np.random.default_rng(7)
    for num_runs in (3, 5, 10):
        scores = rng.normal(100.0, 30.0, size=num_runs)
        ours = stats.run_bootstrap([scores], lambda x: x.mean(-1), reps=50_000, seed=1)
        point, interval = library.get_interval_estimates(
            {"a": scores[:, None]},
            lambda x: np.array([x.mean()]),
            reps=50_000,
            random_state=np.random.RandomState(1),
        )
        assert ours.value == pytest.approx(float(point["a"][0]))
        width = float(interval["a"][1, 0] - interval["a"][0, 0])
        assert ours.low == pytest.approx(float(interval["a"][0, 0]), abs=0.02 * width)
        assert ours.high == pytest.approx(float(interval["a"][1, 0]), abs=0.02 * width)


def test_run_bootstrap_resamples_whole_runs_with_both_arms_together():
    treated, control = np.array([10.0, 20.0, 30.0]), np.array([9.0, 19.0, 29.0])
    difference = stats.run_bootstrap([treated, control], lambda t, c: (t - c).mean(-1))
    assert (difference.value, difference.low, difference.high) == (1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="one score per run"):
        stats.run_bootstrap([treated, control[:2]], lambda t, c: t.mean(-1))


def test_run_level_paired_counts_seeds_and_needs_three_runs_for_an_interval():
    # seed 0 gains +129 on average, seed 1 loses 4: a start-state CI would call this a win
    treated = [[900.0, 880.0], [700.0, 704.0]]
    control = [[770.0, 752.0], [704.0, 708.0]]
    two = stats.run_level_paired(treated, control)
    assert two["seed_differences"] == [129.0, -4.0]
    assert (two["seeds_improved"], two["seeds"]) == (1, 2)
    assert "run_difference_low" not in two  # 2 runs: no run-level interval
    three = stats.run_level_paired([*treated, [500.0]], [*control, [400.0]])
    assert three["seeds_improved"] == 2
    assert three["run_difference_low"] < 0 < three["run_difference_high"]


def test_run_level_mean_gives_each_seed_and_an_interval_over_seeds_from_three():
    two = stats.run_level_mean([[1.0, 3.0], [10.0, 10.0]])
    assert two == {"seed_returns": [2.0, 10.0]}  # 2 runs: no run-level interval
    three = stats.run_level_mean([[1.0, 3.0], [10.0], [6.0, 6.0, 6.0]])
    assert three["seed_returns"] == [2.0, 10.0, 6.0]
    # resampling 3 runs: the interval spans the seeds' means (a start-state one would not)
    assert 2.0 <= three["run_return_low"] < 6.0 < three["run_return_high"] <= 10.0


def test_no_relative_gain_over_a_policy_within_noise_of_zero():
    """A smoke ablation's policy returns around 0 gave -3500% [-482826, -340]: now none."""
    from boots_trl.training.paired import paired_statistics

    noisy_zero = [[-3.0, 2.5, -0.5, 1.5, -1.0]]
    assert not stats.gain_is_defined(noisy_zero)
    row = paired_statistics([[30.0, 31.0, 29.0, 35.0, 28.0]], noisy_zero)
    assert row["gain"] is None and row["gain_low"] is None and row["gain_high"] is None
    assert row["difference"] == pytest.approx(30.7)
    assert "seed_gains" not in row
    clear = [[10.0, 11.0, 9.0, 12.0, 10.0]]
    assert stats.gain_is_defined(clear)
    row = paired_statistics([[20.0, 22.0, 18.0, 24.0, 20.0]], clear)
    assert row["gain"] == pytest.approx(1.0)


def test_console_and_tables_print_a_gain_in_the_same_unit():
    from boots_trl.experiments.ablation import NO_GAIN, format_gain, gain_cell

    assert format_gain(0.397) == "+39.7%"
    assert gain_cell({"gain": 0.397, "gain_low": 0.1, "gain_high": 0.5}).startswith("+39.7%")
    assert format_gain(None) == gain_cell({"gain": None}) == NO_GAIN
