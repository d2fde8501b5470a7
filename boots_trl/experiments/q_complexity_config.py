"""Settings of the Q-complexity experiment (``recipes/q_complexity.py``) and their check,
torch-free (the recipe answers ``--help`` and a bad setting before torch loads)."""

from __future__ import annotations

from dataclasses import dataclass

from boots_trl.config import ConfigError, check_output_path, check_seed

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
    # 10: H = 10 decisions, as the paper states. 11: ten Bellman backups applied to Q = r
    # (eleven reward terms), the convention that reproduces the paper's fractions (results.md).
    horizons: tuple[int, ...] = (10, 11)
    gamma: float = 1.0
    seed: int = 0
    workers: int = 2
    output_dir: str = "outputs/q_complexity"
    log_dir: str = ""  # TensorBoard; "" = <output_dir>/tb


def validate(cfg: QComplexityConfig) -> QComplexityConfig:
    """Reject bad settings before solving anything, naming the key."""
    for name in ("num_mdps", "workers"):
        if getattr(cfg, name) < 1:
            raise ConfigError(f"{name} must be >= 1, got {getattr(cfg, name)}")
    if not cfg.horizons or min(cfg.horizons) < 1:
        raise ConfigError(
            f"horizons must list horizons >= 1, e.g. horizons=[10,11]; got {cfg.horizons}"
        )
    if not 0.0 <= cfg.gamma <= 1.0:
        raise ConfigError(f"gamma must be in [0, 1], got {cfg.gamma}")
    check_seed(cfg.seed)
    if not cfg.output_dir.strip():
        raise ConfigError("output_dir must name a directory, got '' (it would write into '.')")
    check_output_path(cfg.output_dir, "output_dir", folders=() if cfg.log_dir else ("tb",))
    if cfg.log_dir:
        check_output_path(cfg.log_dir, "log_dir", folders=("tb",))
    return cfg
