"""MBSAC and BOOTS-MBSAC on MuJoCo (`alg:mbsac`, `sec:mbsac`).

MBSAC: after ``init_random_frames`` uniform-random steps the authors' Fixup dynamics model is
pretrained ``mbsac.pretrain_steps`` Adam steps (per-sample RMS loss); then per real env step
``mbsac.policy_updates_per_step`` x (``mbsac.model_updates_per_policy_update`` model steps, one
SAC update on 64 real transitions + 64 replay states rolled 3 steps through the model by the
current policy, in a :class:`~boots_trl.envs.LearnedModelEnv`). SAC with a fixed alpha.
Evaluation, TensorBoard, checkpoints and ``resume=true``: the package's online trainer, as
``recipes/sac_boots.py``; BOOTS-MBSAC (k = 4) plans with the model trained alongside.

    python recipes/mbsac_boots.py env=halfcheetah preset=cpu seed=0 run_dir=outputs/mbsac_hc_s0
    python recipes/mbsac_boots.py env=humanoid seed=0 threads=4      # paper scale (GPU box)

Config: ``boots_trl.training.MbsacBootsConfig`` + ``recipes/configs/mbsac_boots/`` (the env
group holds the authors' per-env settings).
"""

from __future__ import annotations

from pathlib import Path

from boots_trl.config import compose_config, run_cli
from boots_trl.training.config import MbsacBootsConfig, validate_mbsac_boots

NAME = "mbsac_boots"
CONFIG_DIR = Path(__file__).resolve().parent / "configs" / NAME


def resolve_config(overrides: list[str]) -> MbsacBootsConfig:
    """The validated config for ``section.key=value`` overrides (tests, notebooks)."""
    return validate_mbsac_boots(compose_config(MbsacBootsConfig, NAME, CONFIG_DIR, overrides))


def main(cfg: MbsacBootsConfig) -> dict:
    """Train MBSAC, evaluate MBSAC and BOOTS-MBSAC periodically; print and return the summary."""
    from boots_trl.training.algorithms import summary_line, train  # torch: after the check

    summary = train(cfg, NAME)
    print(summary_line(NAME, summary))
    return summary


if __name__ == "__main__":
    run_cli(NAME, MbsacBootsConfig, validate_mbsac_boots, main, CONFIG_DIR)
