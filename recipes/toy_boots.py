"""Reproduce `fig:random-MDP`: DQN, model-based planning and BOOTS-DQN on the listed MDP.

DQN of several widths (TorchRL ``DQNLoss`` + ``QValueActor``), BOOTS-DQN (the width-64 DQN
acting with ``BootsPlanner``: k-step exhaustive lookahead through a model learned from every
sample of its run, Q at the leaves), model-based planning over the whole horizon, and the MBPO /
SLBO baselines, all against the exact optimum of ``solve``. The experiment lives in
``boots_trl.experiments.toy``; budgets are ``recipes/configs/toy_boots/budget/*.yaml``.

    python recipes/toy_boots.py                        # default budget, 3 seeds (~10 min)
    python recipes/toy_boots.py budget=long            # one update per env step, 5 seeds (~30 min)
    python recipes/toy_boots.py budget=paper           # the paper's scale (days on a CPU)
    python recipes/toy_boots.py budget=tiny seeds=[0] output_dir=/tmp/toy
"""

from __future__ import annotations

from pathlib import Path

from boots_trl.config import compose_config, run_cli
from boots_trl.experiments.toy_config import ToyBootsConfig, validate

NAME = "toy_boots"
CONFIG_DIR = Path(__file__).resolve().parent / "configs" / NAME


def resolve_config(overrides: list[str]) -> ToyBootsConfig:
    """The validated config for ``key=value`` overrides (tests, notebooks)."""
    return validate(compose_config(ToyBootsConfig, NAME, CONFIG_DIR, overrides))


def main(cfg: ToyBootsConfig) -> dict:
    """Train and evaluate every agent; the table is printed by the experiment."""
    from boots_trl.experiments.toy import run  # torch: after the check

    summary = run(cfg)
    print(f"{NAME}: figure, table and summary.json in {cfg.output_dir}")
    return summary


if __name__ == "__main__":
    run_cli(NAME, ToyBootsConfig, validate, main, CONFIG_DIR, dir_key="output_dir")
