"""Settings of the BOOTS ablation (``recipes/boots_ablation.py``) and their check, torch-free
(the recipe answers ``--help`` and a bad setting before torch loads)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from boots_trl.compat import SchemaError, upgrade
from boots_trl.config import (
    ConfigError,
    check_output_path,
    check_seed,
    config_from_dict,
    dotlist_overrides,
    register_dotlist_field,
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
    # afresh, the earlier results.json kept as results.previous.json (results.previous-1.json,
    # ... when that exists)
    resume: bool = True
    # pool rows of different envs, or of checkpoints at different env steps, into one table
    # (refused otherwise; the table then says what it pooled)
    pool: bool = False


# settings a resumed ablation may change: which cells it asks for, not how each is evaluated
# (out_dir too: a copied or moved ablation resumes where it was)
RESUME_FREE_KEYS = frozenset(
    {"runs", "horizons", "dynamics", "threads", "resume", "merge", "plan_errors", "out_dir", "pool"}
)
register_dotlist_field(AblationConfig, "planner", PlannerConfig)


def planner_overrides(cfg: AblationConfig) -> dict:
    """``cfg.planner`` as a nested dict of typed values (``ConfigError`` on a bad entry)."""
    return dotlist_overrides(PlannerConfig, cfg.planner, "planner")


def run_planner(run_dir: str | Path) -> PlannerConfig:
    """The planner settings a training run in ``run_dir`` evaluated BOOTS with (torch-free)."""
    from boots_trl.training.run_dir import read_config_json

    stored = read_config_json(Path(run_dir) / "config.json")["config"]
    return config_from_dict(EvalConfig, stored.get("eval", {})).planner


def merged_planner(cfg: AblationConfig, planner: PlannerConfig, run_dir: str | Path):
    """A run's ``planner`` with the ablation's overrides, checked for a SAC agent."""
    try:
        merged = planner.with_overrides(**planner_overrides(cfg))
    except (TypeError, ValueError) as error:
        raise ConfigError(f"planner: {error}") from None
    validate_planner(merged, f"planner (merged with {run_dir}'s eval.planner): ")
    return merged


RESULT_ROW_KEYS = {"run": str, "variant": str, "k": int, "return": (int, float)}


def read_results(path: str | Path, name: str) -> dict:
    """An ablation's ``results.json`` (``name``: the key it was given by), checked to hold
    what a merge, a resume and the report read: rows with their run, variant, k and return,
    each episode's start seed and return, in today's form (:func:`boots_trl.compat.upgrade`).
    ``ConfigError``, one line, naming what is wrong."""
    path = Path(path)
    try:
        payload = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise ConfigError(
            f"{name}: {path} cannot be read as an ablation's results.json (truncated or not "
            f"JSON? {error})"
        ) from None
    check_results(payload, f"{name}: {path}")
    try:
        return upgrade(payload, f"{name}: {path}")
    except SchemaError as error:
        raise ConfigError(str(error)) from None


def check_results(payload: object, where: str) -> None:
    """``ConfigError`` (one line, starting with ``where``) unless ``payload`` holds what an
    ablation's results.json does (:func:`read_results`)."""
    rows = payload.get("rows") if isinstance(payload, dict) else None
    if not isinstance(rows, list):
        raise ConfigError(f"{where} is not an ablation's results.json (no list 'rows')")
    for number, row in enumerate(rows):
        bad = [
            key
            for key, kind in RESULT_ROW_KEYS.items()
            if not isinstance(row, dict) or not isinstance(row.get(key), kind)
        ]
        if not bad and row["variant"] not in ("policy", *DYNAMICS):
            bad = ["variant"]
        episodes = row.get("episodes", []) if isinstance(row, dict) else []
        if not bad and (
            not isinstance(episodes, list)
            or not all(isinstance(e, dict) and {"start_seed", "return"} <= set(e) for e in episodes)
        ):
            bad = ["episodes"]
        if bad:
            raise ConfigError(f"{where}: row {number} has no valid {', '.join(bad)}")
    for key in ("config", "provenance", "run_configs"):
        if not isinstance(payload.get(key, {}), dict):
            raise ConfigError(f"{where}: {key!r} is not an object")
    for key in ("summary", "model_errors", "model_fits", "plan_errors"):
        if not isinstance(payload.get(key, []), list):
            raise ConfigError(f"{where}: {key!r} is not a list")


def row_env(row: dict) -> str | None:
    """The env of a row (from its ``<env>-<recipe>-seed<seed>`` identity), if recorded."""
    identity = row.get("identity")
    return identity.split("-", 1)[0] if isinstance(identity, str) else None


def check_pooling(cells: list[tuple[str, str | None, int | None]], pool: bool) -> None:
    """``cells``: ``(run, env, checkpoint env steps)`` of every table row to be; refuses,
    unless ``pool``, rows of more than one env or of checkpoints at different env steps."""
    envs = sorted({env for _, env, _ in cells if env is not None})
    if len(envs) > 1 and not pool:
        raise ConfigError(
            f"the runs are of {len(envs)} envs ({', '.join(envs)}): one table would pool them; "
            "give pool=true to pool them, or one ablation per env"
        )
    frames = sorted({f for _, _, f in cells if f is not None})
    if len(frames) > 1 and not pool:
        at = ", ".join(sorted({f"{run} at {f}" for run, _, f in cells if f is not None}))
        raise ConfigError(
            f"the rows would be of checkpoints at different env steps ({at}): one table would "
            "pool them; give pool=true to pool them, checkpoint_frames= for one checkpoint, or "
            "another out_dir"
        )


def validate_settings(cfg: AblationConfig) -> AblationConfig:
    """The checks that need no run directory (a sweep checks its ablation_overrides with
    them before the runs exist)."""
    check_seed(cfg.seed)
    if cfg.device:
        from boots_trl.training.config import check_device

        check_device(cfg.device)
    if not cfg.runs and not cfg.merge:
        raise ConfigError("runs must name at least one run directory")
    names = [Path(r).name for r in cfg.runs]
    shared = sorted({n for n in names if names.count(n) > 1})
    if shared:  # rows and TensorBoard runs are labelled by the folder's name
        raise ConfigError(f"runs must have different folder names; shared: {shared}")
    if not cfg.horizons or min(cfg.horizons) < 1:
        raise ConfigError(f"horizons must be >= 1, got {cfg.horizons}")
    for key in ("horizons", "dynamics"):  # a repeated cell would be evaluated twice
        values = getattr(cfg, key)
        if len(set(values)) != len(values):
            raise ConfigError(f"{key} must not repeat, got {list(values)}")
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
    from boots_trl.config import check_threads

    check_threads(cfg.threads)
    if cfg.ensemble_planning and cfg.ensemble_planning not in ENSEMBLE_PLANNING:
        raise ConfigError(
            f"ensemble_planning must be '' or one of {ENSEMBLE_PLANNING}, got "
            f"{cfg.ensemble_planning!r}"
        )
    if cfg.model_kind and cfg.model_kind not in MODEL_KINDS:
        raise ConfigError(f"model_kind must be '' or one of {MODEL_KINDS}, got {cfg.model_kind!r}")
    if cfg.model_kind and cfg.refit_steps < 1:
        raise ConfigError("model_kind= fits a fresh model: give refit_steps >= 1")
    for key in ("refit_steps", "checkpoint_frames"):
        if getattr(cfg, key) < 0:
            raise ConfigError(f"{key} must be >= 0, got {getattr(cfg, key)}")
    return cfg


def validate(cfg: AblationConfig) -> AblationConfig:
    """Reject bad settings, inputs and outputs before any evaluation, naming the key."""
    check_output_path(cfg.out_dir, "out_dir", folders=("tb",))
    if cfg.merge:
        missing = [m for m in cfg.merge if not Path(m).is_file()]
        if missing:
            raise ConfigError(f"merge: no such results.json: {missing}")
        check_seed(cfg.seed)
        rows = [r for m in cfg.merge for r in read_results(m, "merge")["rows"]]
        check_pooling([(r["run"], row_env(r), r.get("frames")) for r in rows], cfg.pool)
        return cfg
    validate_settings(cfg)
    earlier = Path(cfg.out_dir) / "results.json"
    earlier_rows = []
    if cfg.resume and earlier.is_file():
        earlier_rows = read_results(earlier, f"out_dir={cfg.out_dir} (resume=true)")["rows"]
    # the run directories last: reading their checkpoints loads torch
    from boots_trl.training.bundle import refuse_retired

    for run in cfg.runs:
        refuse_retired(run)
    missing = [r for r in cfg.runs if not (Path(r) / "config.json").is_file()]
    if missing:
        raise ConfigError(f"runs without config.json (not a training run dir?): {missing}")
    for run in cfg.runs:  # the overrides merged with each run's planner, before any evaluation
        merged_planner(cfg, run_planner(run), run)
    cells = [(r["run"], row_env(r), r.get("frames")) for r in earlier_rows]
    for run in cfg.runs:
        label = Path(run).name + (f"@{cfg.checkpoint_frames}" if cfg.checkpoint_frames else "")
        frames = run_checkpoint(cfg, run)
        before = sorted({f for r, _, f in cells if r == label and f is not None and f != frames})
        if before:
            raise ConfigError(
                f"out_dir={cfg.out_dir} holds cells of {label} at {before[0]} env steps, but its "
                f"checkpoint is now at {frames}: resuming would mix checkpoints in one table; "
                "give another out_dir, or resume=false to start afresh there"
            )
        cells.append((label, run_env(run), frames))
    check_pooling(cells, cfg.pool)
    return cfg


def run_env(run_dir: str | Path) -> str:
    """The env a training run in ``run_dir`` was trained on (its config.json)."""
    from boots_trl.training.run_dir import read_config_json

    env = read_config_json(Path(run_dir) / "config.json")["config"].get("env", "HalfCheetah")
    return str(env).removesuffix("-v5")


def run_checkpoint(cfg: AblationConfig, run_dir: str | Path) -> int:
    """The env steps of the checkpoint the ablation evaluates in ``run_dir`` (its newest
    intact one, or ``checkpoint_frames``'s), checked against the run's config.json."""
    from boots_trl.training.bundle import is_bundle
    from boots_trl.training.checkpoints import (
        checkpoint_step,
        list_checkpoints,
        newest_intact_checkpoint,
    )
    from boots_trl.training.run_dir import check_checkpoint_matches, read_config_json

    run_dir = Path(run_dir)
    if is_bundle(run_dir):  # one agent at one step, no checkpoint to look up
        return validate_bundle_run(cfg, run_dir)
    if cfg.checkpoint_frames == 0:
        checkpoint = newest_intact_checkpoint(run_dir / "checkpoints", report=lambda *_: None)
        if checkpoint is None:
            raise ConfigError(
                f"runs without an intact checkpoint (nothing to evaluate): [{str(run_dir)!r}]"
            )
    else:
        folders = [*list_checkpoints(run_dir / "checkpoints"), *list_checkpoints(run_dir / "kept")]
        found = [p for p in folders if checkpoint_step(p) == cfg.checkpoint_frames]
        if not found:
            steps = sorted(checkpoint_step(p) for p in folders)
            raise ConfigError(
                f"checkpoint_frames={cfg.checkpoint_frames}: {run_dir} has checkpoints at "
                f"{steps or 'none'}"
            )
        checkpoint = found[0]
    stored = read_config_json(run_dir / "config.json")
    check_checkpoint_matches(stored["config"], {}, checkpoint, f"runs: {run_dir}")
    return int(checkpoint_step(checkpoint))


def validate_bundle_run(cfg: AblationConfig, bundle: str | Path) -> int:
    """An evaluation bundle as a run: intact, at ``checkpoint_frames`` (when given), and
    nothing asked of it that needs the replay buffer it does not hold; its env steps."""
    from boots_trl.training.bundle import check_bundle

    frames = int(check_bundle(Path(bundle))["bundle"]["frames"])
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
    return frames
