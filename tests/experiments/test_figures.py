"""Figures read at a glance: the ablation's horizon axis and gain panel, the toy's log axis,
the training curves' legend (``ablation.plot``, ``toy.plot_panels``,
``report.plot_training_curves``)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from boots_trl.experiments.ablation import plot  # noqa: E402
from boots_trl.experiments.toy import ToyBootsConfig, plot_panels  # noqa: E402
from boots_trl.report.figures import plot_training_curves  # noqa: E402


def _summary(gain: float, ks=(1, 2, 4, 8)) -> list[dict]:
    policy = {"variant": "policy", "k": 0, "return_mean": 1.0, "return_low": 0.5}
    rows = [{**policy, "return_high": 1.5}]
    for variant in ("model", "oracle"):
        for k in ks:
            rows.append(
                {"variant": variant, "k": k, "return_mean": 2.0, "return_low": 1.0,
                 "return_high": 3.0, "gain": gain, "gain_low": gain - 0.1, "gain_high": gain + 0.1}
            )  # fmt: skip
    return rows


def _tick_labels(axis) -> list[str]:
    """The labels of the x ticks inside the axis' view (matplotlib also keeps those outside)."""
    axis.figure.canvas.draw()
    low, high = sorted(axis.get_xlim())
    ticks = zip(axis.get_xticks(), axis.get_xticklabels(), strict=True)
    return [label.get_text() for x, label in ticks if low <= x <= high and label.get_text()]


@pytest.mark.parametrize(("gain", "scale"), [(0.3, "linear"), (-5000.0, "symlog")])
def test_the_ablation_figure_labels_k_and_keeps_its_gain_panel_readable(tmp_path, gain, scale):
    """The horizon axis reads k = 1, 2, 4, 8 (not 2^0 ...); a gain of -500,000% (a policy
    return near 0) turns the gain panel symlog instead of squashing every other point."""
    figure = plot(_summary(gain), tmp_path / "ablation.png", "title")
    returns, gains = figure.axes
    assert _tick_labels(returns) == _tick_labels(gains) == ["1", "2", "4", "8"]
    assert gains.get_yscale() == scale and returns.get_yscale() == "linear"
    assert (scale == "symlog") == ("symlog" in gains.get_ylabel())
    (legend,) = figure.legends  # one, below the panels
    box = legend.get_window_extent()
    assert not any(box.overlaps(axis.get_window_extent()) for axis in figure.axes)
    plt.close(figure)
    one_k = plot(_summary(gain, ks=(4,)), tmp_path / "bars.png", "title")  # bars
    assert one_k.axes[1].get_yscale() == scale
    plt.close(one_k)


def test_the_toy_figure_has_tick_labels_on_its_log_axis_at_a_tiny_budget(tmp_path):
    cfg = ToyBootsConfig(budget="tiny", seeds=(0,), widths=(16,), boots_width=16, boots_k=(1,))
    cfg = ToyBootsConfig(**{**cfg.__dict__, "baselines": ()})
    history = [{"trajectories": t, "dqn": 0.5, "boots": {1: 0.6}, "planning": 0.7}
               for t in (8, 16, 32, 64)]  # fmt: skip
    results = {"dqn": {16: [{"history": history}]}, "planning": [{"history": history}]}
    figure = plot_panels(results, cfg, tmp_path / "toy.png")
    for axis in figure.axes:
        assert _tick_labels(axis) == ["10", "20", "50"], axis.get_title()
        legend = axis.get_legend().get_window_extent()  # below its panel, over no curve
        assert not legend.overlaps(axis.get_window_extent()), axis.get_title()
    plt.close(figure)


def test_the_training_curves_legend_sits_below_the_panels(tmp_path):
    runs = [
        {"setting": setting, "seed": seed, "env": "Hopper", "recipe": "sac_boots",
         "evals": [{"frames": f, "policy_return": f / 10} for f in (10_000, 20_000)],
         "critic_loss": [{"frames": f, "median": 1.0 + seed} for f in (10_000, 20_000)]}
        for setting in ("full observation", "full observation, critic lr 0.001")
        for seed in (0, 1)
    ]  # fmt: skip
    figure = plot_training_curves({"runs": runs}, tmp_path / "curves.png")
    assert all(axis.get_legend() is None for axis in figure.axes)
    (legend,) = figure.legends
    assert len(legend.get_texts()) == 4
    figure.canvas.draw()
    box = legend.get_window_extent()
    for axis in figure.axes:  # over no curve: the legend and the panels do not overlap
        assert not box.overlaps(axis.get_window_extent()), axis.get_title()
    plt.close(figure)
