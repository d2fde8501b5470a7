"""The page's figures drawn from data files (toy curves, ablations, the headline, the
frontier, training curves); each ``plot_*`` returns the figure it saved."""

from __future__ import annotations

import math
from pathlib import Path

from boots_trl.report.data import load_results, of_kind
from boots_trl.report.sections.ablations import is_comparison
from boots_trl.report.sections.headline import (
    ALIVE_BONUS,
    HUMANOID_EPISODE_STEPS,
    adds_to_headline_table,
    headline_points,
)
from boots_trl.report.sections.sac_settings import public_references

PUBLIC_STYLE = {"MBPO": ("s--", "tab:orange"), "DHMBPO": ("^:", "tab:green")}


def errorbars(ax, steps: list[float], estimates: list[dict], **style) -> None:
    """Means with their 95% interval as error bars."""
    means = [e["return_mean"] for e in estimates]
    low = [m - e["return_low"] for m, e in zip(means, estimates, strict=True)]
    high = [e["return_high"] - m for m, e in zip(means, estimates, strict=True)]
    ax.errorbar(steps, means, yerr=[low, high], marker="o", capsize=3, **style)


def plot_headline(results: dict[str, dict], path: Path, env: str = "Humanoid"):
    """`fig:comparison` as measured on ``env``: MBSAC and BOOTS-MBSAC (mean, 95% CI) against
    env steps, the earlier replicate faded; SAC and BOOTS-SAC where measured; public MBPO /
    DHMBPO's published means beside them."""
    import matplotlib.pyplot as plt

    every = headline_points(results, "MBSAC", env)
    fig, ax = plt.subplots(figsize=(5.6, 3.6))
    for kept in (False, True):
        points = [p for p in every if p["kept"] == kept]
        if not points:
            continue
        shift = 3 if kept else 0  # thousands of steps: beside an earlier point at the same step
        steps = [sum(p["frames"]) / len(p["frames"]) / 1000 + shift for p in points]
        suffix = " (bundled agents)" if kept else " (earlier replicate)"
        style = {"alpha": 1.0, "ls": "-"} if kept else {"alpha": 0.45, "ls": "--"}
        for key, label, colour in (("policy", "MBSAC (policy)", "tab:grey"),
                                   ("boots", "BOOTS-MBSAC, k = 4", "tab:blue")):  # fmt: skip
            errorbars(ax, steps, [p[key] for p in points], color=colour, label=label + suffix,
                      **style)  # fmt: skip
    sac = headline_points(results, "SAC", env)
    if sac:  # beside the bundled MBSAC points, on the other side of the step
        steps = [sum(p["frames"]) / len(p["frames"]) / 1000 - 3 for p in sac]
        for key, label, colour in (("policy", "SAC (policy)", "tab:brown"),
                                   ("boots", "BOOTS-SAC, k = 4", "tab:purple")):  # fmt: skip
            errorbars(ax, steps, [p[key] for p in sac], color=colour,
                      label=label + " (bundled agents)", ls="-")  # fmt: skip
    for algo, ref in public_references(results)["model_based"][env].items():
        marker, colour = PUBLIC_STYLE.get(algo, ("x:", "k"))
        public = sorted(ref["returns"].items())
        ax.plot([f / 1000 for f, _ in public], [v for _, v in public], marker, color=colour,
                label=f"{algo} (published)")  # fmt: skip
    runs = "/".join(map(str, sorted({p["boots"]["runs"] for p in every or sac})))
    starts = "/".join(map(str, sorted({p["boots"]["starts"] for p in every or sac})))
    ax.set(xlabel="env steps (thousands)", ylabel="return (1000-step episodes)",
           title=f"{env}-v5: {runs} seeds x {starts} paired starts")  # fmt: skip
    alive = ALIVE_BONUS[env] * HUMANOID_EPISODE_STEPS
    ax.axhline(alive, color="k", ls=":", lw=1, label=f"alive bonus alone, 1000 steps ({alive:.0f})")
    ax.legend(fontsize=7, loc="upper left")  # the upper left stays empty: early steps score low
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    return fig


def plot_frontier(data: dict, path: Path):
    """Gain (with its interval) against model transitions per action (the load-independent
    cost; the table has the ms), one colour per agent, log-x."""
    import matplotlib.pyplot as plt

    from boots_trl.experiments.frontier import model_steps_per_action

    fig, ax = plt.subplots(figsize=(6.4, 3.8), dpi=90)
    for index, agent in enumerate(data["agents"]):
        points = sorted(
            (p for p in agent["points"] if p["gain"] is not None),
            key=lambda p: model_steps_per_action(p, agent["k"]),
        )
        if not points:
            continue
        cost = [model_steps_per_action(p, agent["k"]) for p in points]
        gain = [100 * p["gain"] for p in points]
        error = [[100 * (p["gain"] - p["gain_low"]) for p in points],
                 [100 * (p["gain_high"] - p["gain"]) for p in points]]  # fmt: skip
        ax.errorbar(cost, gain, yerr=error, fmt="o", ms=4, capsize=2, alpha=0.8,
                    color=f"C{index}", label=agent["label"])  # fmt: skip
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xscale("log")
    ax.set(xlabel="model transitions per planned action (log scale)",
           ylabel="BOOTS gain over the policy (%)")  # fmt: skip
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    return fig


def plot_training_curves(data: dict, path: Path):
    """Return and critic loss against env steps: one colour per setting, one line style per
    seed (a training_curves data file)."""
    import matplotlib.pyplot as plt

    settings = sorted({r["setting"] for r in data["runs"]})
    colours = dict(zip(settings, plt.rcParams["axes.prop_cycle"].by_key()["color"], strict=False))
    styles = ["-", "--", ":", "-."]
    fig, (ret, loss) = plt.subplots(1, 2, figsize=(9, 3.4))
    envs = sorted({r["env"] for r in data["runs"]})
    recipes = sorted({r["recipe"] for r in data["runs"]})
    for r in sorted(data["runs"], key=lambda r: (r["setting"], r["seed"])):
        style = dict(color=colours[r["setting"]], ls=styles[r["seed"] % len(styles)], lw=1.4)
        setting = r["setting"]
        if all(o.startswith("full observation") for o in settings):  # say only what differs
            setting = setting.removeprefix("full observation").removeprefix(", ") or "ours"
        evals = [e for e in r["evals"] if "policy_return" in e]
        ret.plot([e["frames"] / 1000 for e in evals], [e["policy_return"] for e in evals], **style)
        points = r["critic_loss"]
        loss.plot([c["frames"] / 1000 for c in points], [c["median"] for c in points], **style,
                  label=f"{setting}, seed {r['seed']}")  # fmt: skip
    ret.set(xlabel="env steps (k)", ylabel="deterministic return", title="evaluation return")
    loss.set(xlabel="env steps (k)", ylabel="critic loss (window median)", yscale="log",
             title="SAC critic loss")  # fmt: skip
    handles, labels = loss.get_legend_handles_labels()  # one legend below both panels
    columns = min(4 if max(map(len, labels)) < 30 else 2, len(labels))
    fig.legend(handles, labels, loc="lower center", ncol=columns, fontsize=7)
    algorithms = [r.removesuffix("_boots").upper() for r in recipes]
    fig.suptitle(f"{', '.join(algorithms)} on {', '.join(envs)}-v5: training", fontsize=10)
    fig.tight_layout(rect=(0, 0.06 * math.ceil(len(labels) / columns) + 0.02, 1, 1))
    fig.savefig(path, dpi=80)
    return fig


def plot_ablation(data: dict, path: Path):
    """An ablation file's return and gain against k (``boots_trl.experiments.ablation.plot``)."""
    from boots_trl.experiments.ablation import figure_title, plot, summarise

    rows = data["rows"]
    runs = len({r["run"] for r in rows})
    starts = max(len(r.get("episodes") or [0]) for r in rows)
    frames = ", ".join(sorted({f"{r['frames'] // 1000}k" for r in rows}))
    plural = "s" if runs != 1 else ""
    title = figure_title(rows, f"{runs} run{plural} x {starts} starts at {frames} env steps")
    return plot(summarise(rows), path, title)


def draw_figures(results_dir: str | Path, figures_dir: str | Path) -> list[Path]:
    """Redraw every figure that comes from a data file; the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from boots_trl.experiments.toy import replot

    figures_dir, results = Path(figures_dir), load_results(results_dir)
    jobs = []  # (path, draw) in page order
    for name, target in (
        ("toy_boots", "random_mdp.png"),
        ("toy_boots_long", "random_mdp_long.png"),
    ):
        if name in results:
            source = Path(results_dir) / f"{name}.json"
            jobs.append((figures_dir / "toy_boots" / target, lambda p, s=source: replot(s, p)))
    if headline_points(results):
        jobs.append((figures_dir / "results" / "headline_humanoid.png",
                     lambda p: plot_headline(results, p)))  # fmt: skip
    if headline_points(results, "MBSAC", "Ant") or headline_points(results, "SAC", "Ant"):
        jobs.append((figures_dir / "results" / "headline_ant.png",
                     lambda p: plot_headline(results, p, "Ant")))  # fmt: skip
    for name, data in of_kind(results, "planner_frontier").items():
        jobs.append(
            (figures_dir / "results" / f"{name}.png", lambda p, d=data: plot_frontier(d, p))
        )
    for name, data in of_kind(results, "training_curves").items():
        jobs.append((figures_dir / "results" / f"{name}.png",
                     lambda p, d=data: plot_training_curves(d, p)))  # fmt: skip
    for name, data in of_kind(results, "boots_ablation").items():
        if not is_comparison(data) or adds_to_headline_table(data):  # it has its own subsection
            jobs.append((figures_dir / "results" / f"{name}.png",
                         lambda p, d=data: plot_ablation(d, p)))  # fmt: skip
    written = []
    for path, draw in jobs:
        path.parent.mkdir(parents=True, exist_ok=True)
        figure = draw(path)
        if figure is not None and not isinstance(figure, Path):
            plt.close(figure)
        written.append(path)
    return written
