"""Reproduce `sec:random_mdp` and `app:random_generated_mdps`: how complex are Q* and pi*?

Solves 1000 RAND and 1000 SEMI-RAND MDPs exactly and writes the histograms of optimal-policy
pieces (`fig:histogram`), the fractions above 100 / 1000 pieces next to the paper's 8.6% /
68.7%, two example MDPs (`fig:truly_random`) and the listed MDP's piece counts. The
experiment lives in ``boots_trl.experiments.q_complexity``.

    python recipes/q_complexity.py                       # 1000 + 1000 MDPs, both cores
    python recipes/q_complexity.py num_mdps=100 workers=1 horizons=[10] output_dir=/tmp/qc
"""

from __future__ import annotations

from pathlib import Path

from boots_trl.config import compose_config, run_cli
from boots_trl.experiments.q_complexity_config import QComplexityConfig, validate

NAME = "q_complexity"
CONFIG_DIR = Path(__file__).resolve().parent / "configs" / NAME


def resolve_config(overrides: list[str]) -> QComplexityConfig:
    """The validated config for ``key=value`` overrides (tests, notebooks)."""
    return validate(compose_config(QComplexityConfig, NAME, CONFIG_DIR, overrides))


def main(cfg: QComplexityConfig) -> dict:
    """Solve, summarise, plot; return the summary (printed by the experiment)."""
    from boots_trl.experiments.q_complexity import run  # torch: after the check

    summary = run(cfg)
    print(f"{NAME}: outputs in {cfg.output_dir}")
    return summary


if __name__ == "__main__":
    run_cli(NAME, QComplexityConfig, validate, main, CONFIG_DIR, dir_key="output_dir")
