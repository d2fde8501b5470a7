"""Settings of the BOOTS ablation (``recipes/boots_ablation.py``) and their check, torch-free
(the recipe answers ``--help`` and a bad setting before torch loads)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from boots_trl.config import (
    ConfigError,
    config_from_dict,
    dotlist_overrides,
    register_dotlist_field,
    register_moved_keys,
)
from boots_trl.models.config import MODEL_KINDS
from boots_trl.planners.config import PlannerConfig
from boots_trl.training.config import ENSEMBLE_PLANNING, EvalConfig, validate_planner

DYNAMICS = ("model", "oracle")
# one colour per method in every panel and figure (ablation, report, sweep)


@dataclass(frozen=True)
class AblationConfig:
    """What to evaluate; planner settings default to each run's own ``eval`` section."""

    runs: tuple[str, ...] = ("outputs/HalfCheetah__sac_boots__s0",)  # sac_boots's default run
    horizons: tuple[int, ...] = (1, 2, 4, 8, 16)
    dynamics: tuple[str, ...] = DYNAMICS
    episodes: int = 5  # per variant and run, from the same seeded start states (paired)
    max_steps: int = 1000  # episode cap
    seed: int = 0  # eval env and planner seed
    # 0 = each run's newest intact checkpoint; N = its checkpoint at N env steps (BOOTS along
    # training: one ablation per checkpoint, rows labelled <run>@<N>)
    checkpoint_frames: int = 0
    refit_steps: int = 0  # extra model fitting on the run's buffer first (0: the saved model)
    # "" = plan with the run's own model; "mlp" / "fixup" / "ensemble" = a fresh model of that
    # kind (the run's other model settings), fit refit_steps steps on the run's replay buffer
    model_kind: str = ""
    # the planner: each run's own eval.planner with these PlannerConfig overrides merged on
    # (docs/planner.md); on the command line planner.cem.keep_elites=0 planner.compile=false
    # (or planner='["cem.keep_elites=0"]'); the horizon is set per cell from horizons
    planner: tuple[str, ...] = ()
    # "" = the run's eval.ensemble_planning; with an ensemble model: "mean", "trajectory",
    # "min" or "lcb" (how BOOTS uses its members, docs/planner.md)
    ensemble_planning: str = ""
    # also measure whether BOOTS picks model errors that flatter it: at up to 32 states of a
    # deterministic-policy episode, each k's executed candidate and the policy's own actions
    # scored through the model and through the oracle (cem_noise; results.json "plan_errors")
    plan_errors: bool = False
    out_dir: str = "outputs/boots_ablation"
    threads: int = 1
    device: str = ""  # "" = the device each run was trained on
    # instead of evaluating: merge the rows of earlier results.json files (ablations of
    # different runs done in parallel) and summarise / plot them together
    merge: tuple[str, ...] = ()
    # keep the finished cells of an earlier ablation in out_dir (same settings; new runs,
    # horizons and dynamics may be added) and evaluate only the missing ones; false: start
    # afresh, the earlier results.json kept as results.previous.json
    resume: bool = True


# settings a resumed ablation may change: which cells it asks for, not how each is evaluated
# (out_dir too: a copied or moved ablation resumes where it was)
RESUME_FREE_KEYS = frozenset(
    {"runs", "horizons", "dynamics", "threads", "resume", "merge", "plan_errors", "out_dir"}
)
# the planner settings the ablation took as keys of its own before `planner` (a dotlist of
# PlannerConfig overrides): old key -> the PlannerConfig field
OLD_PLANNER_KEYS = {
    "num_candidates": "cem.num_candidates",
    "num_iterations": "cem.num_iterations",
    "num_elites": "cem.num_elites",
    "objective": "objective",
    "warm_start_std": "cem.warm_start_std",
    "method": "method",
    "action_init": "cem.action_init",
    "autocast": "autocast",
    "compile": "compile",
    "keep_elites": "cem.keep_elites",
}
register_moved_keys(
    AblationConfig, {old: f"planner.{new}=..." for old, new in OLD_PLANNER_KEYS.items()}
)
register_dotlist_field(AblationConfig, "planner", PlannerConfig)


def planner_overrides(cfg: AblationConfig) -> dict:
    """``cfg.planner`` as a nested dict of typed values (``ConfigError`` on a bad entry)."""
    return dotlist_overrides(PlannerConfig, cfg.planner, "planner")


def run_planner(run_dir: str | Path) -> PlannerConfig:
    """The planner settings a training run in ``run_dir`` evaluated BOOTS with (torch-free)."""
    from boots_trl.training.config import migrate_eval_section
    from boots_trl.training.run_dir import read_config_json

    stored = migrate_eval_section(read_config_json(Path(run_dir) / "config.json")["config"])
    return config_from_dict(EvalConfig, stored.get("eval", {})).planner


def merged_planner(cfg: AblationConfig, planner: PlannerConfig, run_dir: str | Path):
    """A run's ``planner`` with the ablation's overrides, checked for a SAC agent."""
    try:
        merged = planner.with_overrides(**planner_overrides(cfg))
    except TypeError as error:
        raise ConfigError(f"planner: {error}") from None
    validate_planner(merged, f"planner (merged with {run_dir}'s eval.planner): ")
    return merged


def migrate_ablation_config(config: dict) -> dict:
    """An older results.json's config (planner settings as keys of their own, "" / 0 / None
    meaning the run's) with those keys folded into ``planner`` overrides."""
    old = {k: config[k] for k in OLD_PLANNER_KEYS if k in config}
    if not old:
        return config
    entries = list(config.get("planner", []))
    for key, value in old.items():
        if value in ("", 0, None):
            continue
        value = None if key == "autocast" and value == "float32" else value
        text = "null" if value is None else str(value).lower() if isinstance(value, bool) else value
        entries.append(f"{OLD_PLANNER_KEYS[key]}={text}")
    rest = {k: v for k, v in config.items() if k not in OLD_PLANNER_KEYS}
    return {**rest, "planner": entries}


def validate(cfg: AblationConfig) -> AblationConfig:
    """Reject bad settings early, naming the key."""
    if cfg.merge:
        missing = [m for m in cfg.merge if not Path(m).is_file()]
        if missing:
            raise ConfigError(f"merge: no such results.json: {missing}")
        return cfg
    if not cfg.runs:
        raise ConfigError("runs must name at least one run directory")
    names = [Path(r).name for r in cfg.runs]
    shared = sorted({n for n in names if names.count(n) > 1})
    if shared:  # rows and TensorBoard runs are labelled by the folder's name
        raise ConfigError(f"runs must have different folder names; shared: {shared}")
    if not cfg.horizons or min(cfg.horizons) < 1:
        raise ConfigError(f"horizons must be >= 1, got {cfg.horizons}")
    bad = [d for d in cfg.dynamics if d not in DYNAMICS]
    if bad or not cfg.dynamics:
        raise ConfigError(f"dynamics must be a non-empty subset of {DYNAMICS}, got {cfg.dynamics}")
    if cfg.plan_errors and "model" not in cfg.dynamics:
        raise ConfigError("plan_errors=true compares the learned model with the oracle: add model")
    overrides = planner_overrides(cfg)
    if "horizon" in overrides:
        raise ConfigError("planner=[horizon=...]: the ablation sets k per cell, give horizons=")
    method = overrides.get("method", "")
    if cfg.plan_errors and method not in ("", "auto", "cem_noise"):
        raise ConfigError(f"plan_errors=true needs method=cem_noise, got planner.method={method!r}")
    for key in ("episodes", "max_steps", "threads"):
        if getattr(cfg, key) < 1:
            raise ConfigError(f"{key} must be >= 1, got {getattr(cfg, key)}")
    if cfg.ensemble_planning and cfg.ensemble_planning not in ENSEMBLE_PLANNING:
        raise ConfigError(
            f"ensemble_planning must be '' or one of {ENSEMBLE_PLANNING}, got "
            f"{cfg.ensemble_planning!r}"
        )
    if cfg.model_kind and cfg.model_kind not in MODEL_KINDS:
        raise ConfigError(f"model_kind must be '' or one of {MODEL_KINDS}, got {cfg.model_kind!r}")
    if cfg.model_kind and cfg.refit_steps < 1:
        raise ConfigError("model_kind= fits a fresh model: give refit_steps >= 1")
    for key in ("refit_steps", "seed", "checkpoint_frames"):
        if getattr(cfg, key) < 0:
            raise ConfigError(f"{key} must be >= 0, got {getattr(cfg, key)}")
    # the run directories last: reading their checkpoints loads torch
    missing = [r for r in cfg.runs if not (Path(r) / "config.json").is_file()]
    if missing:
        raise ConfigError(f"runs without config.json (not a training run dir?): {missing}")
    for run in cfg.runs:  # the overrides merged with each run's planner, before any evaluation
        merged_planner(cfg, run_planner(run), run)
    from boots_trl.training.bundle import is_bundle

    bundles = [r for r in cfg.runs if is_bundle(r)]
    for bundle in bundles:
        validate_bundle_run(cfg, bundle)
    directories = [r for r in cfg.runs if r not in bundles]
    if cfg.checkpoint_frames == 0:
        from boots_trl.training.checkpoints import newest_intact_checkpoint

        broken = [
            r
            for r in directories
            if newest_intact_checkpoint(Path(r) / "checkpoints", report=lambda *_: None) is None
        ]
        if broken:
            raise ConfigError(f"runs without an intact checkpoint (nothing to evaluate): {broken}")
    if cfg.checkpoint_frames > 0:
        from boots_trl.training.checkpoints import checkpoint_step, list_checkpoints

        for run in directories:
            folders = [
                *list_checkpoints(Path(run) / "checkpoints"),
                *list_checkpoints(Path(run) / "kept"),
            ]
            steps = [checkpoint_step(p) for p in folders]
            if cfg.checkpoint_frames not in steps:
                raise ConfigError(
                    f"checkpoint_frames={cfg.checkpoint_frames}: {run} has checkpoints at "
                    f"{sorted(steps) or 'none'}"
                )
    return cfg


def validate_bundle_run(cfg: AblationConfig, bundle: str) -> None:
    """An evaluation bundle as a run: intact, at ``checkpoint_frames`` (when given), and
    nothing asked of it that needs the replay buffer it does not hold."""
    from boots_trl.training.bundle import check_bundle

    frames = check_bundle(Path(bundle))["bundle"]["frames"]
    if cfg.checkpoint_frames and cfg.checkpoint_frames != frames:
        raise ConfigError(
            f"checkpoint_frames={cfg.checkpoint_frames}: the bundle {bundle} holds the agent at "
            f"{frames} env steps"
        )
    if cfg.refit_steps or cfg.model_kind:
        raise ConfigError(
            f"refit_steps={cfg.refit_steps} / model_kind={cfg.model_kind!r} fit a model on the "
            f"run's replay buffer, which the bundle {bundle} does not hold: use the training "
            "run's directory, or refit_steps=0 and model_kind=''"
        )
