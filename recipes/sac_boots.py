"""SAC and BOOTS-SAC on MuJoCo (`sec:benchmark`, `alg:boots`).

Trains SAC (TorchRL ``SACLoss``, twin Q, auto alpha, UTD 1 after uniform-random warm-up) with
the package's online trainer (``boots_trl.training``). Every ``eval.interval`` env steps it
evaluates the deterministic and stochastic policy and BOOTS-SAC: CEM in the policy's noise
space, ``min(Q1, Q2)`` at the leaves, through a delta-MLP model trained alongside SAC and
refit on the replay buffer before the evaluation, with the known reward / termination;
optionally also through the oracle dynamics (``eval.oracle=true``).

    python recipes/sac_boots.py env=hopper eval.planner.horizon=8 seed=1 run_dir=outputs/hopper_s1
    python recipes/sac_boots.py preset=smoke run_dir=/tmp/smoke
    python recipes/sac_boots.py run_dir=outputs/hc_s0 resume=true
    python recipes/sac_boots.py -m seed=0,1          # one process per seed
    python recipes/sac_boots.py --help               # groups and keys; --cfg job: the config

Config: ``boots_trl.training.SacBootsConfig`` + ``recipes/configs/sac_boots/``.
"""

from __future__ import annotations

from pathlib import Path

from boots_trl.config import compose_config, run_cli
from boots_trl.training.config import SacBootsConfig, validate_sac_boots

NAME = "sac_boots"
CONFIG_DIR = Path(__file__).resolve().parent / "configs" / NAME


def resolve_config(overrides: list[str]) -> SacBootsConfig:
    """The validated config for ``section.key=value`` overrides (tests, notebooks)."""
    return validate_sac_boots(compose_config(SacBootsConfig, NAME, CONFIG_DIR, overrides))


def main(cfg: SacBootsConfig) -> dict:
    """Train SAC, evaluate SAC and BOOTS-SAC periodically; print and return the summary."""
    from boots_trl.training.algorithms import summary_line, train  # torch: after the check

    summary = train(cfg, NAME)
    print(summary_line(NAME, summary))
    return summary


if __name__ == "__main__":
    run_cli(NAME, SacBootsConfig, validate_sac_boots, main, CONFIG_DIR)
