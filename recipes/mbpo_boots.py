"""MBPO and BOOTS-MBPO on MuJoCo (Janner et al. 2019; the paper's third base agent,
`sec:benchmark`).

MBPO: SAC trained on batches of 5% real and 95% model transitions; every
``mbpo.model_train_interval`` env steps a probabilistic ensemble (``GaussianEnsembleDynamics``,
MBPO's 7 x 4 x 200 swish members) is trained on the real data and ``mbpo.rollout_batch_size``
real states are rolled through it by the current policy (rollout length on MBPO's
schedule). Evaluation, TensorBoard, checkpoints and ``resume=true``: the package's online
trainer; BOOTS-MBPO (k = 4) plans with the ensemble's elite mean and the SAC critics.

    python recipes/mbpo_boots.py env=hopper preset=cpu seed=0 run_dir=outputs/mbpo_hop_s0
    python recipes/mbpo_boots.py preset=smoke run_dir=/tmp/mbpo_smoke

Config: ``boots_trl.training.MbpoBootsConfig`` + ``recipes/configs/mbpo_boots/`` (the env
group holds the authors' per-env MBPO settings, docs/mbpo.md).
"""

from __future__ import annotations

from pathlib import Path

from boots_trl.config import compose_config, run_cli
from boots_trl.training.config import MbpoBootsConfig, validate_mbpo_boots

NAME = "mbpo_boots"
CONFIG_DIR = Path(__file__).resolve().parent / "configs" / NAME


def resolve_config(overrides: list[str]) -> MbpoBootsConfig:
    """The validated config for ``section.key=value`` overrides (tests, notebooks)."""
    return validate_mbpo_boots(compose_config(MbpoBootsConfig, NAME, CONFIG_DIR, overrides))


def main(cfg: MbpoBootsConfig) -> dict:
    """Train MBPO, evaluate MBPO and BOOTS-MBPO periodically; print and return the summary."""
    from boots_trl.training.algorithms import summary_line, train  # torch: after the check

    summary = train(cfg, NAME)
    print(summary_line(NAME, summary))
    return summary


if __name__ == "__main__":
    run_cli(NAME, MbpoBootsConfig, validate_mbpo_boots, main, CONFIG_DIR)
