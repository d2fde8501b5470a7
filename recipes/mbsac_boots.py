"""MBSAC and BOOTS-MBSAC on MuJoCo (`alg:mbsac`, `sec:mbsac`).

MBSAC: after ``init_random_frames`` uniform-random steps the authors' Fixup dynamics model is
pretrained ``mbsac.pretrain_steps`` Adam steps (per-sample RMS loss); then per real env step
``mbsac.policy_updates_per_step`` x (``mbsac.model_updates_per_policy_update`` model steps, one
SAC update on 64 real transitions + 64 replay states rolled 3 steps through the model by the
current policy, in a :class:`~boots_trl.envs.LearnedModelEnv`). SAC with a fixed alpha.
Evaluation (shared with ``recipes/sac_boots.py``): the deterministic and stochastic policy and
BOOTS-MBSAC (k = 4, CEM in the policy's noise space) with the model trained alongside (no
refit: ``model.steps_per_fit=0``); optionally the oracle. Collection, TensorBoard, progress
bar, checkpoints and ``resume=true`` are sac_boots.py's.

    python recipes/mbsac_boots.py preset=halfcheetah_cpu seed=0 run_dir=outputs/mbsac_hc_s0
    python recipes/mbsac_boots.py preset=humanoid seed=0 threads=4   # paper scale (GPU box)
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

from boots_trl import keys
from boots_trl.agents import MBSACConfig, SACConfig, mbsac_update
from boots_trl.config import import_script
from boots_trl.envs import LearnedModelEnv, reward_fn, termination_fn
from boots_trl.models import DynamicsConfig, fit_with_config

sac_boots = import_script(Path(__file__).resolve().parent / "sac_boots.py")


@dataclass(frozen=True)
class MbsacBootsConfig(sac_boots.SacBootsConfig):
    """sac_boots.py's config with MBSAC's defaults and its ``mbsac`` section."""

    init_random_frames: int = 10_000
    sac: SACConfig = field(default_factory=lambda: SACConfig(alpha_init=0.2, fixed_alpha=True))
    model: DynamicsConfig = field(
        default_factory=lambda: DynamicsConfig(
            kind="fixup",
            loss="rms",
            batch_size=64,
            normalize_action=False,
            steps_per_fit=0,
            updates_per_frame=0.0,  # MBSAC trains the model in its own update
        )
    )
    mbsac: MBSACConfig = field(default_factory=MBSACConfig)
    run_dir: str = "outputs/mbsac_boots"
    exp_name: str = "mbsac_boots"


CONFIG_CLASS = MbsacBootsConfig
build_run = sac_boots.build_run


def validate(cfg: MbsacBootsConfig) -> MbsacBootsConfig:
    """sac_boots.py's checks plus MBSAC's."""
    cfg = sac_boots.validate(cfg)
    cfg.mbsac.validate()
    if cfg.model.updates_per_frame:
        raise ValueError(
            "model.updates_per_frame is sac_boots.py's schedule; MBSAC trains its model with "
            "mbsac.model_updates_per_policy_update"
        )
    return cfg


def resolve_config(argv: list[str]) -> MbsacBootsConfig:
    """``preset=`` (recipes/configs/mbsac_presets.py) first, then the command line's overrides."""
    return sac_boots.resolve_config(argv, MbsacBootsConfig(), "mbsac_presets.py", validate)


def make_model_env(run) -> LearnedModelEnv:
    """The imagination env over the run's model, with the env's reward / termination."""
    name = run.cfg.env.removesuffix("-v5")
    obs_dim = int(run.env.observation_spec[keys.OBSERVATION].shape[-1])
    done = termination_fn(name) if run.cfg.mbsac.virtual_terminations else None
    action_spec = run.env.full_action_spec[keys.ACTION]
    return LearnedModelEnv(
        run.model, reward_fn(name), done, action_spec, obs_dim, device=run.env.device
    )


def pretrain_model(run, logger) -> None:
    """Fit the model ``mbsac.pretrain_steps`` steps on the random warm-up data (`alg:mbsac`)."""
    cfg = run.cfg
    fit = fit_with_config(
        run.model, run.buffer, cfg.mbsac.pretrain_steps, cfg.model, run.model_optimizer
    )
    frames = run.state["frames"]
    logger.log_scalar("model/val_mse", fit["val_mse"], frames)
    logger.log_scalar("model/train_loss", fit["train_loss"], frames)
    sac_boots.tqdm.write(
        f"[model pretraining] {cfg.mbsac.pretrain_steps} steps: val MSE {fit['val_mse']:.4g}"
    )


def make_mbsac_update():
    """``update(run, batch)`` for the shared loop: MBSAC's updates for the collected frames."""
    model_env: list[LearnedModelEnv] = []

    def update(run, data):
        if not model_env:
            model_env.append(make_model_env(run))
        cfg = run.cfg
        losses = None
        for _ in range(run.due("mbsac", data.numel(), cfg.mbsac.policy_updates_per_step)):
            losses = mbsac_update(
                run.agent,
                run.model,
                run.model_optimizer,
                model_env[0],
                run.buffer,
                cfg.mbsac,
                cfg.model,
            )
            run.state["updates"] += 1
        return losses

    return update


def main(cfg: MbsacBootsConfig) -> dict:
    """Train MBSAC, evaluate MBSAC and BOOTS-MBSAC periodically; return the summary."""
    cfg = validate(cfg)
    return sac_boots.train(
        cfg,
        build_run,
        make_mbsac_update(),
        recipe="mbsac_boots",
        before_updates=pretrain_model,
    )


if __name__ == "__main__":
    main(resolve_config(sys.argv[1:]))
