"""Reproduce `sec:random_mdp` and `app:random_generated_mdps`: how complex are Q* and pi*?

Generates RAND and SEMI-RAND MDPs (H = 10), solves each exactly, and writes the histograms of
optimal-policy pieces (`fig:histogram`), the fractions above 100 / 1000 pieces next to the
paper's 8.6% / 68.7%, the dynamics and Q* of two example MDPs (`fig:truly_random`), and the
piece counts of the listed MDP next to the paper's 765 and ~4e4.

    python recipes/q_complexity.py                       # 1000 + 1000 MDPs, both cores
    python recipes/q_complexity.py num_mdps=100 workers=1 output_dir=/tmp/qc

Counting convention: pieces of the first decision step (10 steps to go), undiscounted
(gamma = 1), neighbours merged when slope and value agree to 1e-9 (relative).
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from torchrl.record.loggers import TensorboardLogger  # noqa: E402
from tqdm import tqdm  # noqa: E402

from boots_trl.config import apply_overrides, config_to_dict  # noqa: E402
from boots_trl.envs import PiecewiseLinearMDP, paper_semi_rand_mdp  # noqa: E402
from boots_trl.piecewise import PiecewiseLinear, solve  # noqa: E402
from boots_trl.piecewise.batch import make_generated_mdp, solve_many  # noqa: E402

PAPER = {
    "rand_fraction_above_100": 0.086,
    "semi_rand_fraction_above_1000": 0.687,
    "listed_policy_pieces": 765,
    "listed_q_pieces_approx": 4e4,
}
THRESHOLDS = {"rand": 100, "semi_rand": 1000}


@dataclass(frozen=True)
class QComplexityConfig:
    """Defaults of the recipe (override with ``key=value``)."""

    num_mdps: int = 1000
    horizon: int = 10
    gamma: float = 1.0
    seed: int = 0
    workers: int = 2
    output_dir: str = "outputs/q_complexity"
    log_dir: str = "runs"
    exp_name: str = "q_complexity"


def run_generator(kind: str, cfg: QComplexityConfig) -> list[dict]:
    """Solve ``cfg.num_mdps`` MDPs of one generator with a progress bar; sorted by seed."""
    seeds = range(cfg.seed, cfg.seed + cfg.num_mdps)
    results = [
        summary.as_dict()
        for summary in tqdm(
            solve_many(kind, seeds, cfg.horizon, cfg.gamma, cfg.workers),
            total=cfg.num_mdps,
            desc=f"solving {kind}",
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


def plot_histograms(pieces: dict[str, np.ndarray], path: Path) -> plt.Figure:
    """`fig:histogram`: histogram of optimal-policy pieces per generator."""
    figure, axes = plt.subplots(1, 2, figsize=(8, 3), dpi=90)
    for axis, (kind, counts) in zip(axes, pieces.items(), strict=True):
        bins = np.logspace(0, np.log10(max(counts.max(), 10)) + 0.05, 30)
        axis.hist(counts, bins=bins, color="tab:blue")
        axis.axvline(THRESHOLDS[kind], color="tab:red", ls="--", label=f"{THRESHOLDS[kind]} pieces")
        axis.set_xscale("log")
        axis.set_xlabel("pieces of the optimal policy")
        axis.set_title(f"{kind.upper().replace('_', '-')} ({counts.size} MDPs)")
        axis.legend(fontsize=8)
    axes[0].set_ylabel("MDPs")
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


def main(cfg: QComplexityConfig) -> dict:
    """Run the experiment; returns (and writes) the JSON summary."""
    output_dir = Path(cfg.output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    logger = TensorboardLogger(exp_name=cfg.exp_name, log_dir=cfg.log_dir)
    logger.log_hparams(config_to_dict(cfg))
    start = time.perf_counter()
    per_kind = {kind: run_generator(kind, cfg) for kind in ("rand", "semi_rand")}
    solve_seconds = time.perf_counter() - start
    pieces = {kind: np.array([r["policy_pieces"] for r in rows]) for kind, rows in per_kind.items()}

    summary: dict = {"config": config_to_dict(cfg), "solve_seconds": solve_seconds, "paper": PAPER}
    for kind, counts in pieces.items():
        q_total = np.array([sum(r["q_pieces"]) for r in per_kind[kind]])
        summary[kind] = {
            "above_threshold": fraction_above(counts, THRESHOLDS[kind]),
            "policy_pieces_median": float(np.median(counts)),
            "policy_pieces_max": int(counts.max()),
            "q_pieces_total_median": float(np.median(q_total)),
        }
        logger.log_scalar(
            f"{kind}/fraction_above_{THRESHOLDS[kind]}",
            summary[kind]["above_threshold"]["fraction"],
            0,
        )
        logger.log_scalar(f"{kind}/policy_pieces_median", summary[kind]["policy_pieces_median"], 0)
        logger.log_histogram(f"{kind}/policy_pieces_log10", np.log10(counts), step=0, bins=30)
    summary["listed_mdp"] = listed_mdp_counts(cfg.horizon, cfg.gamma)
    for name, counts in summary["listed_mdp"].items():
        logger.log_scalar(f"listed/{name}/policy_pieces", counts["policy_pieces"], 0)
        logger.log_scalar(f"listed/{name}/q_pieces_total", counts["q_pieces_total"], 0)

    most_complex_rand = per_kind["rand"][int(np.argmax(pieces["rand"]))]["seed"]
    examples = {
        f"RAND seed {most_complex_rand}": make_generated_mdp(
            "rand", most_complex_rand, cfg.horizon, cfg.gamma
        ),
        "SEMI-RAND listed (app:implement_toy)": paper_semi_rand_mdp(cfg.horizon, cfg.gamma),
    }
    figures = {
        "histogram": plot_histograms(pieces, output_dir / "policy_pieces_histogram.png"),
        "truly_random": plot_examples(examples, output_dir / "truly_random_examples.png"),
    }
    for tag, figure in figures.items():
        logger.experiment.add_figure(f"figures/{tag}", figure, global_step=0)
        plt.close(figure)
    logger.experiment.flush()
    with open(output_dir / "summary.json", "w") as handle:
        json.dump(summary, handle, indent=2)
    with open(output_dir / "per_mdp.json", "w") as handle:
        json.dump(per_kind, handle)
    print(
        json.dumps(
            {k: summary[k] for k in ("rand", "semi_rand", "listed_mdp", "solve_seconds")}, indent=2
        )
    )
    return summary


if __name__ == "__main__":
    main(apply_overrides(QComplexityConfig(), sys.argv[1:]))
