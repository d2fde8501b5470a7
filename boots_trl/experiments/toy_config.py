"""Settings of the toy experiment (``recipes/toy_boots.py``) and their check, torch-free (the
recipe answers ``--help`` and a bad setting before torch loads)."""

from __future__ import annotations

from dataclasses import dataclass

from boots_trl.config import ConfigError, check_output_path, check_seed


@dataclass(frozen=True)
class ToyBootsConfig:
    """Defaults of the recipe = the ``default`` budget (override with ``key=value``)."""

    budget: str = "default"  # the budget group's choice (recipes/configs/toy_boots/budget)
    seeds: tuple[int, ...] = (0, 1, 2)
    widths: tuple[int, ...] = (16, 64, 256, 1024)  # DQN hidden widths (paper: 2^4 .. 2^14)
    boots_width: int = 64  # the DQN that BOOTS plans on top of
    boots_k: tuple[int, ...] = (1, 2, 3, 4)
    num_trajectories: int = 4000  # per DQN run (paper: 1e6)
    num_envs: int = 32  # parallel episodes per collector batch
    updates_per_batch: int = 40  # gradient steps per batch (tutorial: one per env step = N * H)
    num_evals: int = 8  # evaluation points along training
    eval_states: int = 10_000  # U(0, 1) start states per evaluation
    planning_chunk: int = 2000  # start states per exhaustive-planning call (memory)
    planning_curve_states: int = 2000  # model-based planning along training (final: eval_states)
    model_steps_per_eval: int = 4000  # Adam steps (warm-started) on boots_model_data per eval
    boots_model_data: str = "all"  # "all": every sample of the DQN run (alg:boots); "replay"
    diagnose: bool = True  # final eval: BOOTS with the true model / with Q* (docs/toy.md)
    mb_trajectories: int = 1000  # model-based planning's own budget
    mb_model_steps_per_batch: int = 300  # the model needs ~5e3 Adam steps to reach MSE 1e-5
    baselines: tuple[str, ...] = ("mbpo", "slbo")  # model-based policy optimisation (left panel)
    baseline_trajectories: int = 1000  # real trajectories per MBPO / SLBO run
    baseline_iterations_per_batch: int = 8  # MBPO iterations (M rollouts + G updates) per batch
    baseline_model_steps_per_batch: int = 300  # Adam steps on the real replay per batch
    slbo_virtual_episodes: int = 256  # model episodes per PPO iteration
    time_feature: bool = False  # the paper's Q has no time input (docs/toy.md)
    gamma: float = 1.0
    threads: int = 1
    output_dir: str = "outputs/toy_boots"
    log_dir: str = ""  # TensorBoard goes to <log_dir>/tb; "" = <output_dir>/tb


BASELINES = ("mbpo", "slbo")
MODEL_DATA = ("all", "replay")


def validate(cfg: ToyBootsConfig) -> ToyBootsConfig:
    """Reject bad settings before any agent is built, naming the key."""
    if not cfg.seeds or not cfg.widths or min(cfg.widths) < 1:
        raise ConfigError(
            f"seeds and widths (>= 1) must be non-empty, got {cfg.seeds}, {cfg.widths}"
        )
    for seed in cfg.seeds:
        check_seed(seed, "seeds")
    if len(set(cfg.seeds)) != len(cfg.seeds):  # one TensorBoard run and table cell per seed
        raise ConfigError(f"seeds must not repeat, got {list(cfg.seeds)}")
    if not cfg.output_dir.strip():
        raise ConfigError("output_dir must name a directory, got '' (it would write into '.')")
    check_output_path(cfg.output_dir, "output_dir", folders=() if cfg.log_dir else ("tb",))
    if cfg.log_dir:
        check_output_path(cfg.log_dir, "log_dir", folders=("tb",))
    if cfg.boots_width not in cfg.widths:
        raise ConfigError(f"boots_width {cfg.boots_width} must be one of widths {cfg.widths}")
    if not cfg.boots_k or min(cfg.boots_k) < 1:
        raise ConfigError(f"boots_k must list horizons >= 1, got {cfg.boots_k}")
    if cfg.boots_model_data not in MODEL_DATA:
        raise ConfigError(
            f"boots_model_data must be one of {MODEL_DATA}, got {cfg.boots_model_data!r}"
        )
    unknown = [b for b in cfg.baselines if b not in BASELINES]
    if unknown or len(set(cfg.baselines)) != len(cfg.baselines):
        raise ConfigError(
            f"baselines must be distinct names from {BASELINES}, got {cfg.baselines!r}"
        )
    positive = (
        "num_trajectories", "num_envs", "num_evals", "eval_states", "planning_chunk",
        "planning_curve_states", "mb_trajectories", "baseline_trajectories",
        "baseline_iterations_per_batch", "slbo_virtual_episodes", "threads",
    )  # fmt: skip
    for key in positive:
        if getattr(cfg, key) < 1:
            raise ConfigError(f"{key} must be >= 1, got {getattr(cfg, key)}")
    for key in ("updates_per_batch", "model_steps_per_eval", "mb_model_steps_per_batch"):
        if getattr(cfg, key) < 0:
            raise ConfigError(f"{key} must be >= 0, got {getattr(cfg, key)}")
    if cfg.num_trajectories < cfg.num_envs:
        raise ConfigError(
            f"num_trajectories ({cfg.num_trajectories}) must be >= num_envs ({cfg.num_envs})"
        )
    if not 0.0 <= cfg.gamma <= 1.0:
        raise ConfigError(f"gamma must be in [0, 1], got {cfg.gamma}")
    return cfg
