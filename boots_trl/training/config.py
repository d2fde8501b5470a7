"""Configs of the online MuJoCo trainer (SAC / MBSAC + BOOTS evaluation), validated up front.

The dataclasses are the one home of the defaults; ``recipes/configs/<recipe>/`` holds the
per-env and budget YAML presets Hydra merges onto them (:mod:`boots_trl.config`). Every
``validate_*`` checks the whole config, planner and evaluation settings included, before any
env, network or buffer is built.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from boots_trl.agents.config import BranchedRolloutConfig, MBSACConfig, SACConfig
from boots_trl.config import (
    ConfigError,
    check_finite,
    check_seed,
    check_threads,
    config_to_hparams,
)
from boots_trl.models.config import DynamicsConfig
from boots_trl.planners.config import AUTO, PlannerConfig

RUN_DIR_POLICIES = ("refuse", "new")
# the default run directory: one per env, recipe and seed, named as CleanRL / SB3 name runs
# (its name is the run's name over a parent folder in TensorBoard)
RUN_DIR_TEMPLATE = "outputs/{env}__{recipe}__s{seed}"
RUN_DIR_FIELDS = ("env", "recipe", "seed")  # the {placeholders} run_dir may hold


@dataclass(frozen=True)
class EvalConfig:
    """Evaluation schedule, and the BOOTS planner's settings (``planner``: `PlannerConfig`,
    CEM over the policy's noise with ``min(Q1, Q2)`` at the leaves, k = 4)."""

    interval: int = 10_000  # env steps between evaluations
    episodes: int = 5  # per policy (deterministic, stochastic)
    max_steps: int = 1000  # episode cap
    boots: bool = True
    boots_episodes: int = 1  # each plans every step: its cost per action, docs/planner.md
    oracle: bool = False  # also BOOTS with the true dynamics (OracleDynamics)
    # with an ensemble model (model.kind=ensemble): how BOOTS uses its members: "mean" of the
    # elites' predictions; "trajectory": each candidate through one elite (PETS's TS-inf);
    # "min" / "lcb": each candidate through every elite, the worst / mean - std return
    ensemble_planning: str = "mean"
    # the planner (docs/planner.md); its gamma is the agent's (sac.gamma), and compile applies
    # to the learned model only (the MuJoCo oracle plans eagerly)
    planner: PlannerConfig = field(default_factory=PlannerConfig)


@dataclass(frozen=True)
class SacBootsConfig:
    """``recipes/sac_boots.py``: SAC training, SAC / BOOTS-SAC evaluation, checkpoints."""

    preset: str = "default"  # the preset group's choice (recipes/configs/sac_boots/preset)
    env: str = "HalfCheetah"  # MuJoCo task (the env group sets it: env=hopper)
    seed: int = 0
    max_episode_steps: int = 1000  # training episodes (gymnasium TimeLimit, truncation)
    total_frames: int = 100_000
    init_random_frames: int = 5_000  # uniform-random actions, no updates before
    frames_per_batch: int = 50  # collector batch; UTD 1 = frames_per_batch updates per batch
    updates_per_frame: float = 1.0
    buffer_size: int = 1_000_000
    # the recipes compile the SAC loss (sac.compile; SACConfig leaves it off, as TorchRL's
    # sota SAC does): faster updates after a few seconds of compiling per process (measured:
    # bench/sac_throughput.py, docs/sac.md)
    sac: SACConfig = field(default_factory=lambda: SACConfig(compile=True))
    model: DynamicsConfig = field(default_factory=DynamicsConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    checkpoint_interval: int = 10_000  # env steps between checkpoints (and one at the end)
    # > 0: checkpoints at multiples of this many env steps are also kept in <run_dir>/kept/
    # (hard links), beyond the rotation's last two, for evaluations along training
    checkpoint_keep_every: int = 0
    # > 0: an evaluation bundle (agent + model as safetensors, config.json; a few MB, see
    # boots_trl.training.bundle) in <run_dir>/bundles/ at every multiple of this many env steps
    bundle_every: int = 50_000
    # actor and critics ignore absolute positions (gymnasium's default observation has none;
    # the x kept for the reward would otherwise be an unbounded, irrelevant input)
    position_blind_agent: bool = True
    # observation groups (layout names, docs/mujoco.md) the actor and critics also ignore; the
    # Humanoid presets name "cfrc_ext" (why: docs/sac.md, "What differs")
    agent_ignored_groups: tuple[str, ...] = ()
    # config.json, checkpoints/ and the TensorBoard events go below; {env}, {recipe}, {seed}
    # are filled in (run_name)
    run_dir: str = RUN_DIR_TEMPLATE
    resume: bool = False
    # a fresh run (resume=false) in a run_dir that holds a run: "refuse" or "new" (the next
    # free <run_dir>_<n>)
    if_run_dir_exists: str = "refuse"
    threads: int = 1
    device: str = "cpu"  # networks, model, replay and env tensors ("cuda": simulator stays on CPU)


@dataclass(frozen=True)
class MbsacBootsConfig(SacBootsConfig):
    """``recipes/mbsac_boots.py``: sac_boots' config with MBSAC's defaults and section."""

    init_random_frames: int = 10_000
    sac: SACConfig = field(
        default_factory=lambda: SACConfig(alpha_init=0.2, fixed_alpha=True, compile=True)
    )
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


@dataclass(frozen=True)
class MbpoBootsConfig(SacBootsConfig):
    """``recipes/mbpo_boots.py``: MBPO (SAC on branched rollouts of an ensemble) + BOOTS-MBPO."""

    model: DynamicsConfig = field(
        default_factory=lambda: DynamicsConfig(
            kind="ensemble",
            validation_fraction=0.2,  # MBPO's holdout ratio
            steps_per_fit=0,  # BOOTS plans with the model the loop trained
            updates_per_frame=0.0,  # MBPO trains its model every mbpo.model_train_interval
        )
    )
    mbpo: BranchedRolloutConfig = field(default_factory=BranchedRolloutConfig)


ENSEMBLE_PLANNING = ("mean", "trajectory", "min", "lcb")
EVAL_METHODS = (AUTO, "cem_noise", "cem_action")  # the planner's CEM searches (auto: cem_noise)


def _at_least(cfg: object, minimum: int, *names: str, prefix: str = "") -> None:
    for name in names:
        value = getattr(cfg, name)
        if value < minimum:
            raise ConfigError(f"{prefix}{name} must be >= {minimum}, got {value}")


def validate_eval(cfg: EvalConfig) -> None:
    """The evaluation schedule and the planner's settings (checked once, before training)."""
    _at_least(cfg, 1, "interval", "max_steps", "episodes", prefix="eval.")
    _at_least(cfg, 0, "boots_episodes", prefix="eval.")
    if cfg.boots and not 1 <= cfg.boots_episodes <= cfg.episodes:  # BOOTS replays policy starts
        raise ConfigError(
            f"eval.boots_episodes must be in [1, eval.episodes={cfg.episodes}] with "
            f"eval.boots=true (BOOTS plays the policy's first start states), got "
            f"{cfg.boots_episodes}"
        )
    if cfg.ensemble_planning not in ENSEMBLE_PLANNING:
        raise ConfigError(
            f"eval.ensemble_planning must be one of {ENSEMBLE_PLANNING}, got "
            f"{cfg.ensemble_planning!r}"
        )
    validate_planner(cfg.planner, "eval.planner.")


def validate_planner(planner: PlannerConfig, prefix: str) -> None:
    """A SAC agent's planner settings (continuous actions, a policy), keys named with
    ``prefix``."""
    if planner.method not in EVAL_METHODS:
        raise ConfigError(f"{prefix}method must be one of {EVAL_METHODS}, got {planner.method!r}")
    if planner.model_members != 1:  # set per model by eval.ensemble_planning, not by hand
        raise ConfigError(
            f"{prefix}model_members is set from the model: an ensemble with "
            "ensemble_planning=min / lcb plans through every elite; leave it at 1, got "
            f"{planner.model_members}"
        )
    try:
        planner.resolve(discrete=False, has_policy=True)
    except ValueError as error:
        raise ConfigError(f"{prefix}{error}") from None


def check_device(name: str, key: str = "device") -> None:
    """``ConfigError`` unless ``name`` is a CPU or a CUDA device this machine has (torch is
    imported only for devices other than the CPU, so a CPU config checks in well under a
    second)."""
    if name == "cpu":
        return
    import torch

    try:
        device = torch.device(name)
    except RuntimeError:
        raise ConfigError(f"{key} must name a torch device, got {name!r}") from None
    if device.type not in ("cpu", "cuda"):
        raise ConfigError(
            f"{key} must be 'cpu' or 'cuda' (the devices the recipes run on), got {name!r}"
        )
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"{key}={name!r} but torch.cuda.is_available() is False")
    if device.type == "cuda" and (device.index or 0) >= torch.cuda.device_count():
        raise ConfigError(
            f"{key}={name!r} but this machine has {torch.cuda.device_count()} CUDA device(s)"
        )


def validate_sac_boots(cfg: SacBootsConfig) -> SacBootsConfig:
    """Reject bad settings of sac_boots early, naming the key and what is allowed."""
    from boots_trl.envs import LAYOUTS, MUJOCO_ENV_NAMES, group_indices

    if cfg.env.removesuffix("-v5") not in MUJOCO_ENV_NAMES:
        raise ConfigError(f"env must be one of {list(MUJOCO_ENV_NAMES)}, got {cfg.env!r}")
    check_finite(cfg)  # NaN / inf pass the range checks below
    if not cfg.run_dir.strip():
        raise ConfigError("run_dir must name a directory, got '' (it would train into '.')")
    expand_run_dir(cfg, "recipe")  # unknown {placeholders}: one line
    _at_least(cfg, 1, "total_frames", "frames_per_batch", "buffer_size", "checkpoint_interval")
    _at_least(cfg, 1, "max_episode_steps", "threads")
    check_threads(cfg.threads)
    _at_least(cfg, 0, "init_random_frames", "seed", "checkpoint_keep_every", "bundle_every")
    check_seed(cfg.seed)
    if cfg.frames_per_batch > cfg.total_frames:  # one batch would overshoot the budget
        raise ConfigError(
            f"frames_per_batch={cfg.frames_per_batch} must be <= total_frames={cfg.total_frames}"
        )
    if cfg.init_random_frames >= cfg.total_frames:  # the run would end before its first update
        raise ConfigError(
            f"init_random_frames={cfg.init_random_frames} must be below total_frames="
            f"{cfg.total_frames} (no update would run)"
        )
    for section in ("sac", "model"):
        batch = getattr(cfg, section).batch_size
        if batch > cfg.buffer_size:
            raise ConfigError(
                f"buffer_size={cfg.buffer_size} is below {section}.batch_size={batch}: a batch "
                "would repeat transitions; give buffer_size >= the batch size"
            )
    if cfg.updates_per_frame <= 0:
        raise ConfigError(f"updates_per_frame must be > 0, got {cfg.updates_per_frame}")
    for key in ("checkpoint_keep_every", "bundle_every"):  # the steps a batch can end at
        if getattr(cfg, key) % cfg.frames_per_batch:
            raise ConfigError(
                f"{key}={getattr(cfg, key)} must be a multiple of "
                f"frames_per_batch={cfg.frames_per_batch}"
            )
    if cfg.if_run_dir_exists not in RUN_DIR_POLICIES:
        raise ConfigError(
            f"if_run_dir_exists must be one of {RUN_DIR_POLICIES}, got {cfg.if_run_dir_exists!r}"
        )
    check_device(cfg.device)
    validate_eval(cfg.eval)
    try:
        group_indices(cfg.env.removesuffix("-v5"), cfg.agent_ignored_groups)
    except ValueError as error:
        raise ConfigError(f"agent_ignored_groups: {error}") from None
    obs_dim = LAYOUTS[cfg.env.removesuffix("-v5")].obs_dim
    outside = sorted(i for i in cfg.sac.ignored_observation_indices if i >= obs_dim)
    if outside:  # checked here, before the run directory is claimed, not at the build
        raise ConfigError(
            f"sac.ignored_observation_indices {outside} out of range for {cfg.env}'s "
            f"observation of {obs_dim} entries (docs/mujoco.md)"
        )
    if cfg.eval.ensemble_planning != "mean" and cfg.model.kind != "ensemble":
        raise ConfigError(
            f"eval.ensemble_planning={cfg.eval.ensemble_planning!r} needs an ensemble model "
            f"(model.kind=ensemble), got model.kind={cfg.model.kind!r}"
        )
    for section, check in (("sac", cfg.sac.validate), ("model", cfg.model.validate)):
        try:
            check()
        except ValueError as error:
            text = str(error)
            raise ConfigError(
                text if text.startswith(f"{section}.") else f"{section}.{text}"
            ) from None
    return cfg


def run_name(cfg: SacBootsConfig, recipe: str) -> str:
    """``<Env>__<recipe>__s<seed>`` (``HalfCheetah__sac_boots__s0``): what a run is, as
    CleanRL and Stable-Baselines3 name runs; the default run directory's name."""
    return f"{cfg.env.removesuffix('-v5')}__{recipe}__s{cfg.seed}"


def expand_run_dir(cfg: SacBootsConfig, recipe: str) -> str:
    """``cfg.run_dir`` with ``{env}``, ``{recipe}`` and ``{seed}`` filled in (a directory
    without placeholders is returned as given); ``ConfigError`` on any other placeholder."""
    import string

    try:
        names = {name for _, name, _, _ in string.Formatter().parse(cfg.run_dir) if name}
    except ValueError as error:
        raise ConfigError(f"run_dir {cfg.run_dir!r} is not a valid template: {error}") from None
    unknown = sorted(names - set(RUN_DIR_FIELDS))
    if unknown:
        raise ConfigError(
            f"run_dir {cfg.run_dir!r} names unknown placeholders {unknown}; allowed: "
            f"{['{' + name + '}' for name in RUN_DIR_FIELDS]}"
        )
    try:
        return cfg.run_dir.format(env=cfg.env.removesuffix("-v5"), recipe=recipe, seed=cfg.seed)
    except ValueError as error:  # a bad format spec: {seed:q}
        raise ConfigError(f"run_dir {cfg.run_dir!r} is not a valid template: {error}") from None


def refuse_actor_update_every(cfg: SacBootsConfig, recipe: str) -> None:
    """``sac.actor_update_every`` is the SAC trainer's (CleanRL's policy_frequency) only."""
    if cfg.sac.actor_update_every != 1:
        raise ConfigError(
            f"sac.actor_update_every is sac_boots' delayed policy update; {recipe} updates the "
            f"actor every step (set sac.actor_update_every=1), got {cfg.sac.actor_update_every}"
        )


def validate_mbpo_boots(cfg: MbpoBootsConfig) -> MbpoBootsConfig:
    """sac_boots' checks plus MBPO's (its model is the ensemble, trained by the loop)."""
    validate_sac_boots(cfg)
    try:
        cfg.mbpo.validate()
    except ValueError as error:
        raise ConfigError(str(error)) from None
    refuse_actor_update_every(cfg, "mbpo_boots")
    if cfg.model.kind != "ensemble":
        raise ConfigError(
            f"MBPO's model is the ensemble: model.kind must be 'ensemble', got {cfg.model.kind!r}"
        )
    if cfg.model.updates_per_frame:
        raise ConfigError(
            "model.updates_per_frame is sac_boots' schedule; MBPO trains its model every "
            "mbpo.model_train_interval env steps (set model.updates_per_frame=0)"
        )
    return cfg


def validate_mbsac_boots(cfg: MbsacBootsConfig) -> MbsacBootsConfig:
    """sac_boots' checks plus MBSAC's."""
    validate_sac_boots(cfg)
    try:
        cfg.mbsac.validate()
    except ValueError as error:
        raise ConfigError(str(error)) from None
    refuse_actor_update_every(cfg, "mbsac_boots")
    if cfg.model.updates_per_frame:
        raise ConfigError(
            "model.updates_per_frame is sac_boots' schedule; MBSAC trains its model with "
            "mbsac.model_updates_per_policy_update (set model.updates_per_frame=0)"
        )
    return cfg


# TensorBoard HPARAMS: the settings that tell runs apart (run_hparams); config.json and the
# run's "config" text summary hold all of them
RUN_HPARAMS = ("preset", "env", "seed", "total_frames", "init_random_frames")
# the columns the HPARAMS page opens with: what the run is and its budget
FIRST_HPARAMS = ("recipe", "env", "seed", "preset", "total_frames")
SAC_HPARAMS = ("lr", "gamma", "tau", "batch_size", "alpha_init", "fixed_alpha")
SAC_CELLS = ("actor_cells", "qvalue_cells")
MODEL_HPARAMS = ("kind", "lr", "batch_size")
MODEL_KIND_HPARAMS = {
    "mlp": ("cells", "loss"),
    "fixup": ("fixup_units", "fixup_blocks", "loss"),
    "ensemble": (
        "ensemble_members",
        "ensemble_elites",
        "ensemble_hidden",
        "ensemble_layers",
        "ensemble_prediction",
    ),
}
BOOTS_HPARAMS = (
    "planner.horizon",
    "planner.cem.num_candidates",
    "planner.cem.num_iterations",
    "planner.cem.num_elites",
    "planner.objective",
    "planner.method",
    "oracle",
)
ALGORITHM_SECTIONS = ("mbsac", "mbpo")  # a model-based agent's own section, logged whole


def run_hparams(cfg: SacBootsConfig, recipe: str) -> dict[str, int | float | str | bool]:
    """The hparams of an online run: what identifies it and the settings that apply to it.

    ``recipe``, env, seed, budget; SAC's main settings (``sac.qvalue_lr`` / ``sac.alpha_lr``
    when set, ``sac.actor_update_every`` when not 1); the algorithm's schedule
    (``updates_per_frame`` for SAC, the whole ``mbsac.*`` / ``mbpo.*`` section); the model's
    settings of its ``model.kind`` only, and only when a model is used (BOOTS, MBSAC, MBPO,
    or trained alongside SAC); the planner's when BOOTS is evaluated (``model.steps_per_fit``,
    ``eval.ensemble_planning`` with an ensemble). Sequences become strings.
    """
    flat = config_to_hparams(cfg)
    names = [*RUN_HPARAMS, *(f"sac.{k}" for k in SAC_HPARAMS + SAC_CELLS)]
    if cfg.sac.qvalue_lr is not None:
        names.append("sac.qvalue_lr")
    if cfg.sac.actor_update_every != 1:
        names.append("sac.actor_update_every")
    if not cfg.sac.fixed_alpha:
        names.append("sac.target_entropy")
        if cfg.sac.alpha_lr is not None:
            names.append("sac.alpha_lr")
    sections = [s for s in ALGORITHM_SECTIONS if hasattr(cfg, s)]
    if sections:
        names += [k for k in flat if k.split(".", 1)[0] in sections]
    else:
        names += ["updates_per_frame", "model.updates_per_frame"]
    if sections or cfg.eval.boots or cfg.model.updates_per_frame > 0:
        kind_keys = MODEL_KIND_HPARAMS.get(cfg.model.kind, ())
        names += [f"model.{k}" for k in MODEL_HPARAMS + kind_keys]
    if cfg.eval.boots:
        names += [f"eval.{k}" for k in BOOTS_HPARAMS]
        names.append("model.steps_per_fit")
        if cfg.model.kind == "ensemble":
            names.append("eval.ensemble_planning")
    return {"recipe": recipe, **{name: flat[name] for name in dict.fromkeys(names)}}
