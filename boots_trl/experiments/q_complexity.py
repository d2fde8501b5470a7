"""The Q*/pi* complexity experiment (`sec:random_mdp`, `app:random_generated_mdps`).

Generates RAND and SEMI-RAND MDPs (H = 10), solves each exactly, and writes the histograms of
optimal-policy pieces (`fig:histogram`), the fractions above 100 / 1000 pieces next to the
paper's 8.6% / 68.7%, the dynamics and Q* of two example MDPs (`fig:truly_random`), and the
piece counts of the listed MDP next to the paper's 765 and ~4e4.

    python recipes/q_complexity.py                       # 1000 + 1000 MDPs, both cores
    python recipes/q_complexity.py num_mdps=100 workers=1 horizons=[10] output_dir=/tmp/qc

Counting convention: pieces of the first decision step, undiscounted (gamma = 1), neighbours
merged when slope and value agree to 1e-9 (relative). Two horizons are reported: T = 10
decisions (the paper's "H = 10" read literally) and T = 11 (ten Bellman backups applied to
Q = r), which is the reading that reproduces the paper's 8.6% and 68.7%.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from torchrl.record.loggers import TensorboardLogger  # noqa: E402
from tqdm import tqdm  # noqa: E402

from boots_trl.compat import Q_COMPLEXITY_KIND, stamp  # noqa: E402
from boots_trl.config import config_to_dict, keep_earlier, log_config  # noqa: E402
from boots_trl.envs import PiecewiseLinearMDP, paper_semi_rand_mdp  # noqa: E402
from boots_trl.envs.generated import make_generated_mdp, solve_many  # noqa: E402
from boots_trl.experiments.markdown import table  # noqa: E402
from boots_trl.experiments.q_complexity_config import (  # noqa: E402, F401 (exported here too)
    PAPER,
    THRESHOLDS,
    QComplexityConfig,
    validate,
)
from boots_trl.piecewise import PiecewiseLinear, solve  # noqa: E402
from boots_trl.provenance import provenance  # noqa: E402
from boots_trl.training.loop import quiet_torchrl  # noqa: E402
from boots_trl.training.run_dir import write_atomic  # noqa: E402


def run_generator(kind: str, horizon: int, cfg: QComplexityConfig) -> list[dict]:
    """Solve ``cfg.num_mdps`` MDPs of one generator with a progress bar; sorted by seed."""
    seeds = range(cfg.seed, cfg.seed + cfg.num_mdps)
    results = [
        summary.as_dict()
        for summary in tqdm(
            solve_many(kind, seeds, horizon, cfg.gamma, cfg.workers),
            total=cfg.num_mdps,
            desc=f"solving {kind} T={horizon}",
            mininterval=2.0,
        )
    ]
    return sorted(results, key=lambda r: r["seed"])


def fraction_above(pieces: np.ndarray, threshold: int) -> dict:
    """Fraction of MDPs whose optimal policy has more than ``threshold`` pieces, with its s.e."""
    p = float(np.mean(pieces > threshold))
    return {
        "threshold": threshold,
        "fraction": p,
        "std_error": float(np.sqrt(p * (1 - p) / pieces.size)),
    }


def plot_histograms(pieces: dict[int, dict[str, np.ndarray]], path: Path) -> plt.Figure:
    """`fig:histogram`: histogram of optimal-policy pieces per generator (a row per horizon)."""
    figure, axes = plt.subplots(len(pieces), 2, figsize=(8, 2.8 * len(pieces)), dpi=90)
    for row, (horizon, per_kind) in zip(np.atleast_2d(axes), pieces.items(), strict=True):
        for axis, (kind, counts) in zip(row, per_kind.items(), strict=True):
            bins = np.logspace(0, np.log10(max(counts.max(), 10)) + 0.05, 30)
            axis.hist(counts, bins=bins, color="tab:blue")
            threshold = THRESHOLDS[kind]
            share = np.mean(counts > threshold)
            axis.axvline(threshold, color="tab:red", ls="--", label=f"> {threshold}: {share:.1%}")
            axis.set_xscale("log")
            axis.set_xlabel("pieces of the optimal policy")
            name = kind.upper().replace("_", "-")
            axis.set_title(f"{name}, T = {horizon} ({counts.size} MDPs)")
            axis.legend(fontsize=8)
        row[0].set_ylabel("MDPs")
    figure.tight_layout()
    figure.savefig(path)
    return figure


def plot_examples(examples: dict[str, PiecewiseLinearMDP], path: Path) -> plt.Figure:
    """`fig:truly_random`: dynamics f(s, a) and Q*(s, a) of two example MDPs."""
    grid = np.linspace(0.0, 1.0, 4001)[:-1]
    figure, axes = plt.subplots(len(examples), 2, figsize=(8, 3 * len(examples)), dpi=90)
    for row, (title, mdp) in zip(np.atleast_2d(axes), examples.items(), strict=True):
        solution = solve(mdp)
        for action in range(mdp.num_actions):
            row[0].plot(grid, mdp.dynamics_functions[action](grid), label=f"f(s, {action})")
            row[1].plot(grid, solution.q[action](grid), lw=0.6, label=f"Q*(s, {action})")
        row[0].set_title(f"{title}: dynamics")
        q_pieces = "/".join(str(n) for n in solution.stage(0).num_q_pieces)
        row[1].set_title(f"Q*: {q_pieces} pieces, pi*: {solution.num_policy_pieces}")
        for axis in row:
            axis.set_xlabel("s")
            axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path)
    return figure


def listed_mdp_counts(horizon: int, gamma: float) -> dict:
    """Piece counts of the `app:implement_toy` MDP, as printed and with exact kinks 1/3, 2/3."""
    listed = paper_semi_rand_mdp(horizon=horizon, gamma=gamma)
    thirds = PiecewiseLinearMDP(
        tuple(
            PiecewiseLinear.from_points(
                np.arange(4) / 3, np.append(f.left_values, f.right_limits[-1])
            )
            for f in listed.dynamics_functions
        ),
        listed.reward_functions,
        horizon,
        gamma,
        name="listed_exact_thirds",
    )
    out = {}
    for name, mdp in (("as_printed", listed), ("exact_thirds", thirds)):
        solution = solve(mdp)
        out[name] = {
            "policy_pieces": solution.num_policy_pieces,
            "q_pieces_per_action": list(solution.stage(0).num_q_pieces),
            "q_pieces_total": int(sum(solution.stage(0).num_q_pieces)),
            "v_pieces": solution.v.num_pieces,
            "optimal_return": solution.optimal_return,
        }
    return out


def summarise(rows: list[dict], kind: str) -> dict:
    """Fraction above the paper's threshold and piece statistics of one generator."""
    counts = np.array([r["policy_pieces"] for r in rows])
    q_total = np.array([sum(r["q_pieces"]) for r in rows])
    return {
        "above_threshold": fraction_above(counts, THRESHOLDS[kind]),
        "policy_pieces_median": float(np.median(counts)),
        "policy_pieces_max": int(counts.max()),
        "q_pieces_total_median": float(np.median(q_total)),
    }


def pieces_table(summary: dict, num_mdps: int) -> str:
    """The results as markdown: per horizon and generator the fraction above the paper's
    threshold (with its s.e. and the paper's value) and piece statistics; then the listed
    MDP's piece counts next to the paper's."""
    paper = {
        "rand": PAPER["rand_fraction_above_100"],
        "semi_rand": PAPER["semi_rand_fraction_above_1000"],
    }
    shares = []
    for horizon, result in summary["horizons"].items():
        for kind in ("rand", "semi_rand"):
            row, above = result[kind], result[kind]["above_threshold"]
            shares.append([
                horizon, kind.upper().replace("_", "-"), num_mdps,
                f"> {above['threshold']}: {above['fraction']:.3f} +- {above['std_error']:.3f}",
                f"{paper[kind]:.3f}",
                f"{row['policy_pieces_median']:g} / {row['policy_pieces_max']}",
                f"{row['q_pieces_total_median']:g}",
            ])  # fmt: skip
    listed = [
        [horizon, name.replace("_", " "), counts["policy_pieces"],
         "/".join(str(n) for n in counts["q_pieces_per_action"]), counts["q_pieces_total"],
         counts["v_pieces"], f"{counts['optimal_return']:.4f}"]
        for horizon, result in summary["horizons"].items()
        for name, counts in result["listed_mdp"].items()
    ]  # fmt: skip
    return (
        table(["T", "generator", "MDPs", "fraction above threshold (+- s.e.)", "paper (H = 10)",
               "policy pieces median / max", "Q pieces median (both actions)"], shares)
        + f"\nListed MDP (paper: {PAPER['listed_policy_pieces']} policy pieces, "
        f"~{PAPER['listed_q_pieces_approx']:.0e} Q pieces):\n\n"
        + table(["T", "dynamics", "policy pieces", "Q pieces per action", "Q pieces total",
                 "V pieces", "optimal return"], listed)
    )  # fmt: skip


def run(cfg: QComplexityConfig) -> dict:
    """Run the experiment; returns (and writes) the JSON summary."""
    cfg = validate(cfg)
    started = time.perf_counter()
    quiet_torchrl()
    output_dir = Path(cfg.output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    logger = TensorboardLogger(exp_name="tb", log_dir=cfg.log_dir or str(output_dir))
    log_config(logger, cfg, "q_complexity", ())
    summary = stamp(
        {"config": config_to_dict(cfg), "paper": PAPER, "horizons": {}}, Q_COMPLEXITY_KIND
    )
    per_mdp: dict = {}
    pieces: dict[int, dict[str, np.ndarray]] = {}
    for horizon in cfg.horizons:
        start = time.perf_counter()
        rows = {kind: run_generator(kind, horizon, cfg) for kind in ("rand", "semi_rand")}
        result = {kind: summarise(rows[kind], kind) for kind in rows}
        result["solve_seconds"] = time.perf_counter() - start
        result["listed_mdp"] = listed_mdp_counts(horizon, cfg.gamma)
        summary["horizons"][str(horizon)] = result
        per_mdp[str(horizon)] = rows
        pieces[horizon] = {k: np.array([r["policy_pieces"] for r in rows[k]]) for k in rows}
        for kind in rows:
            logger.log_histogram(
                f"T{horizon}/{kind}/policy_pieces_log10",
                np.log10(pieces[horizon][kind]),
                step=0,
                bins=30,
            )
    logger.experiment.add_text("q_complexity/table", pieces_table(summary, cfg.num_mdps), 0)

    horizon = cfg.horizons[0]
    rand_rows = per_mdp[str(horizon)]["rand"]
    most_complex_rand = rand_rows[int(np.argmax(pieces[horizon]["rand"]))]["seed"]
    examples = {
        f"RAND seed {most_complex_rand}, T={horizon}": make_generated_mdp(
            "rand", most_complex_rand, horizon, cfg.gamma
        ),
        f"SEMI-RAND listed, T={horizon}": paper_semi_rand_mdp(horizon, cfg.gamma),
    }
    figures = {
        "histogram": plot_histograms(pieces, output_dir / "policy_pieces_histogram.png"),
        "truly_random": plot_examples(examples, output_dir / "truly_random_examples.png"),
    }
    for tag, figure in figures.items():
        logger.experiment.add_figure(f"figures/{tag}", figure, global_step=0)
        plt.close(figure)
    logger.experiment.flush()
    summary["provenance"] = provenance(time.perf_counter() - started)
    keep_earlier(output_dir / "summary.json")
    write_atomic(output_dir / "summary.json", json.dumps(summary, indent=2))
    keep_earlier(output_dir / "per_mdp.json")
    write_atomic(output_dir / "per_mdp.json", json.dumps(per_mdp))
    print(json.dumps(summary["horizons"], indent=2))
    return summary
