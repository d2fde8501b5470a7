"""Sweeps on Ray Tune: envs x seeds of one training recipe, then the BOOTS ablation of each run.

One trial per (env, seed) trains ``recipe`` into ``<sweep_dir>/runs/<env>-seed<seed>``; once
all are done, one trial per finished run runs ``boots_trl.experiments.ablation`` into
``<sweep_dir>/ablation/<env>-seed<seed>``; the driver then merges every ablation into
``<sweep_dir>/table.md``, ``results.json``, ``sweep.png`` and ``<sweep_dir>/tb/summary``.

Fault tolerance comes from the run directories (docs/usage.md): a trial whose worker dies is
retried by Ray (``max_failures``) and resumes from the run's newest intact checkpoint, so the
env-step count continues and nothing before that checkpoint is lost; a trial whose run dir
holds a finished result (``sweep_trial.json``) returns it at once, so a sweep restarted after
its driver died skips what is done. Ray Tune rather than Hydra's Ray launcher: the launcher
(1.2.2, 2022) pins ``cloudpickle<3`` (TorchRL needs 3.x) and ``boto3``, and has no retries.

    python recipes/sweep.py envs=[hopper,walker2d] seeds=[0,1] \\
        train_overrides=[total_frames=100000] ablation_overrides=[horizons=[1,2,4,8]]
    python recipes/sweep.py address=auto ...      # on a running Ray cluster
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from boots_trl.config import ConfigError, check_output_path, config_markdown, config_to_dict
from boots_trl.training.run_dir import write_atomic

RECIPES = ("sac_boots", "mbsac_boots", "mbpo_boots")
TRIAL_RESULT = "sweep_trial.json"  # written last in a trial's directory: the trial is done


@dataclass(frozen=True)
class SweepConfig:
    """What to sweep and where it runs (``key=value`` overrides; recipes/configs/sweep)."""

    preset: str = "none"  # a prepared sweep (recipes/configs/sweep/preset/), e.g. mbpo_paper
    recipe: str = "sac_boots"  # the training recipe of every run
    envs: tuple[str, ...] = ("halfcheetah",)  # the recipe's env group options
    seeds: tuple[int, ...] = (0, 1)
    train_overrides: tuple[str, ...] = ()  # for every run, e.g. [total_frames=100000]
    # for one env's runs, after train_overrides: "<env>:<override>", e.g. hopper:total_frames=125000
    env_overrides: tuple[str, ...] = ()
    ablation: bool = True  # then boots_ablation on every finished run
    ablation_overrides: tuple[str, ...] = ()  # e.g. [horizons=[1,2,4,8],max_steps=300]
    sweep_dir: str = "outputs/sweep"
    address: str = ""  # "" = a local Ray instance; "auto" or "ray://host:10001" = a cluster
    num_cpus: int = 0  # size of the local instance (0 = every core)
    cpus_per_trial: float = 1.0  # one trial per core by default
    gpus_per_trial: float = 0.0
    max_failures: int = 2  # retries of a trial whose worker died (each resumes)
    dry_run: bool = False  # compose and check every trial's config, print them, start nothing


def validate(cfg: SweepConfig) -> SweepConfig:
    """Reject bad settings before Ray starts, naming the key."""
    if cfg.recipe not in RECIPES:
        raise ConfigError(f"recipe must be one of {RECIPES}, got {cfg.recipe!r}")
    if not cfg.envs or not cfg.seeds:
        raise ConfigError(f"envs and seeds must be non-empty, got {cfg.envs}, {cfg.seeds}")
    if len(set(cfg.envs)) != len(cfg.envs) or len(set(cfg.seeds)) != len(cfg.seeds):
        raise ConfigError(f"envs and seeds must not repeat, got {cfg.envs}, {cfg.seeds}")
    fixed = ("env=", "seed=", "run_dir=", "resume=")
    clash = [o for o in cfg.train_overrides if o.startswith(fixed)]
    if clash:
        raise ConfigError(f"train_overrides may not set env, seed, run_dir or resume: {clash}")
    for item in cfg.env_overrides:
        env, _, override = item.partition(":")
        if env not in cfg.envs or "=" not in override:
            raise ConfigError(
                f"env_overrides items are '<env>:<key>=<value>' with <env> one of {cfg.envs}, "
                f"got {item!r}"
            )
        if override.startswith(fixed):
            raise ConfigError(f"env_overrides may not set env, seed, run_dir or resume: {item!r}")
    clash = [o for o in cfg.ablation_overrides if o.startswith(("runs=", "out_dir=", "merge="))]
    if clash:
        raise ConfigError(f"ablation_overrides may not set runs, out_dir or merge: {clash}")
    if cfg.cpus_per_trial <= 0 or cfg.gpus_per_trial < 0 or cfg.num_cpus < 0:
        raise ConfigError("cpus_per_trial must be > 0, gpus_per_trial and num_cpus >= 0")
    if cfg.max_failures < 0:
        raise ConfigError(f"max_failures must be >= 0, got {cfg.max_failures}")
    check_output_path(cfg.sweep_dir, "sweep_dir")
    return cfg


def trial_name(env: str, seed: int) -> str:
    """``<env>-seed<seed>``: the folder (and TensorBoard run) of one trial."""
    return f"{env}-seed{seed}"


def training_trials(cfg: SweepConfig, configs_root: Path) -> list[dict]:
    """One spec per (env, seed): what a worker needs to compose and train the run."""
    runs = Path(cfg.sweep_dir).resolve() / "runs"
    return [
        {
            "kind": "train",
            "name": trial_name(env, seed),
            "recipe": cfg.recipe,
            "config_dir": str(configs_root / cfg.recipe),
            "dir": str(runs / trial_name(env, seed)),
            "overrides": [f"env={env}", f"seed={seed}", *trial_overrides(cfg, env)],
        }
        for env in cfg.envs
        for seed in cfg.seeds
    ]


def trial_overrides(cfg: SweepConfig, env: str) -> list[str]:
    """``train_overrides``, with ``env``'s own ``env_overrides`` replacing the same keys."""
    own = [o.partition(":")[2] for o in cfg.env_overrides if o.partition(":")[0] == env]
    replaced = {o.split("=", 1)[0] for o in own}
    return [o for o in cfg.train_overrides if o.split("=", 1)[0] not in replaced] + own


def check_trial_configs(
    train_specs: list[dict], ablation_specs: list[dict], here: bool = True
) -> list[object]:
    """Compose (and validate) every training trial's config and the ablation's overrides
    before Ray starts, so a typo fails in a second, naming the trial; the training configs.

    ``here=False`` (a dry run) checks everything but whether this machine has the trials'
    device, so a GPU sweep can be checked on a CPU machine before renting the GPU."""
    from boots_trl.config import compose_config
    from boots_trl.experiments.ablation_config import (
        AblationConfig,
        merged_planner,
        validate_settings,
    )
    from boots_trl.training.algorithms import algorithm

    configs = []
    for spec in train_specs:
        algo = algorithm(spec["recipe"])
        overrides = [*spec["overrides"], f"run_dir={spec['dir']}"]
        try:
            cfg = compose_config(algo.config_class, spec["recipe"], spec["config_dir"], overrides)
            checked = algo.validate(cfg if here else dataclasses.replace(cfg, device="cpu"))
            configs.append(checked if here else cfg)
        except (ConfigError, ValueError) as error:
            raise ConfigError(f"trial {spec['name']}: {error}") from None
    for spec in ablation_specs[:1]:  # the same overrides for every run
        overrides = [f"runs=[{spec['run']}]", f"out_dir={spec['dir']}", *spec["overrides"]]
        try:
            ablation = compose_config(
                AblationConfig, "boots_ablation", spec["config_dir"], overrides
            )
            validate_settings(ablation)  # the runs do not exist yet: all but their checks
            for trial, train_spec in zip(configs, train_specs, strict=True):
                merged_planner(ablation, trial.eval.planner, f"trial {train_spec['name']}")
        except ConfigError as error:
            raise ConfigError(f"ablation_overrides: {error}") from None
    return configs


def ablation_trials(cfg: SweepConfig, configs_root: Path, train_specs: list[dict]) -> list[dict]:
    """One ablation spec per training run."""
    ablations = Path(cfg.sweep_dir).resolve() / "ablation"
    return [
        {
            "kind": "ablation",
            "name": spec["name"],
            "run": spec["dir"],
            "config_dir": str(configs_root / "boots_ablation"),
            "dir": str(ablations / spec["name"]),
            "overrides": list(cfg.ablation_overrides),
        }
        for spec in train_specs
    ]


def finished(spec: dict) -> dict | None:
    """The stored result of a trial that completed (None if it did not)."""
    path = Path(spec["dir"]) / TRIAL_RESULT
    return json.loads(path.read_text()) if path.is_file() else None


def resumable(run_dir: Path) -> bool:
    """Whether a (retried) trial continues ``run_dir``: it holds an intact checkpoint.

    A run that died before its first checkpoint has nothing to continue: what it wrote is
    moved to ``<run_dir>_<n>`` (kept, not deleted) and the run starts again in ``run_dir``.
    """
    from boots_trl.training.checkpoints import newest_intact_checkpoint
    from boots_trl.training.run_dir import holds_a_run, next_free_run_dir

    checkpoints = run_dir / "checkpoints"
    if checkpoints.is_dir() and newest_intact_checkpoint(checkpoints) is not None:
        return True
    if holds_a_run(run_dir):
        aside = next_free_run_dir(run_dir)
        run_dir.rename(aside)
        print(f"{run_dir} holds no intact checkpoint: moved to {aside}, starting again")
    return False


def run_trial(spec: dict) -> dict:
    """Train (or resume) one run, or ablate one finished run; store and return its result."""
    done = finished(spec)
    if done is not None:
        return done
    from boots_trl.config import compose_config

    directory = Path(spec["dir"])
    if spec["kind"] == "train":
        from boots_trl.training.algorithms import algorithm, train

        algo = algorithm(spec["recipe"])
        resume = resumable(directory)
        overrides = [*spec["overrides"], f"run_dir={directory}", f"resume={str(resume).lower()}"]
        cfg = compose_config(algo.config_class, spec["recipe"], spec["config_dir"], overrides)
        summary = train(cfg, spec["recipe"])
        if summary.get("interrupted"):  # stopped by a signal: not done, the retry resumes
            raise RuntimeError(f"trial {spec['name']} stopped by {summary['interrupted']}")
        keep = ("frames", "start_frames", "updates", "seconds", "steps_per_second", "resumed")
        result = {key: summary[key] for key in keep}
        result["last_eval"] = summary["history"][-1] if summary["history"] else {}
    else:
        from boots_trl.experiments.ablation import AblationConfig
        from boots_trl.experiments.ablation import run as run_ablation
        from boots_trl.experiments.ablation import validate as validate_ablation

        overrides = [f"runs=[{spec['run']}]", f"out_dir={directory}", *spec["overrides"]]
        cfg = compose_config(AblationConfig, "boots_ablation", spec["config_dir"], overrides)
        run_ablation(validate_ablation(cfg))
        result = {"results": str(directory / "results.json")}
    result.update(name=spec["name"], kind=spec["kind"], pid=os.getpid())
    write_atomic(directory / TRIAL_RESULT, json.dumps(result, indent=1))
    return result


def _tune_trainable(config: dict) -> None:
    """Ray Tune function trainable: one trial = :func:`run_trial` of ``config["spec"]``."""
    from ray import tune

    result = run_trial(config["spec"])
    tune.report({"done": 1, **{k: v for k, v in result.items() if isinstance(v, int | float)}})


def run_on_ray(
    cfg: SweepConfig, specs: list[dict], stage: str, trainable: Callable | None = None
) -> None:
    """Run ``specs`` as Ray Tune trials (one per core by default), retrying dead workers."""
    from ray import tune

    if not specs:
        return
    resources = {"cpu": cfg.cpus_per_trial, "gpu": cfg.gpus_per_trial}
    tuner = tune.Tuner(
        tune.with_resources(trainable or _tune_trainable, resources),
        param_space={"spec": tune.grid_search(specs)},
        tune_config=tune.TuneConfig(max_concurrent_trials=0, reuse_actors=False),
        run_config=tune.RunConfig(
            name=stage,
            storage_path=str(Path(cfg.sweep_dir).resolve() / "ray"),
            failure_config=tune.FailureConfig(max_failures=cfg.max_failures),
            verbose=1,
        ),
    )
    results = tuner.fit()
    failed = [spec["name"] for spec in specs if finished(spec) is None]
    if failed or results.errors:
        raise RuntimeError(
            f"{stage}: trials {failed} did not finish after {cfg.max_failures} retries; "
            f"errors: {[str(e).splitlines()[0] for e in results.errors]}. Rerun the sweep to "
            "resume them (finished trials are skipped)"
        )


def merge_ablations(cfg: SweepConfig, ablation_specs: list[dict]) -> list[dict]:
    """Per env: the ablation summary over its seeds (mean / std, relative gain)."""
    from boots_trl.experiments.ablation import summarise
    from boots_trl.training.records import AblationRow

    rows_by_env: dict[str, list[AblationRow]] = {}
    for spec in ablation_specs:
        env = spec["name"].rsplit("-seed", 1)[0]
        payload = json.loads((Path(spec["dir"]) / "results.json").read_text())
        rows_by_env.setdefault(env, []).extend(map(AblationRow.from_dict, payload["rows"]))
    return [
        {"env": env, **row}
        for env in cfg.envs
        if env in rows_by_env
        for row in summarise(rows_by_env[env])
    ]


def markdown_table(table: list[dict]) -> str:
    """env x (policy, BOOTS model / oracle per k): the ablation's table with an env column."""
    from boots_trl.experiments.ablation import markdown_table as ablation_table

    return ablation_table(table, group_columns=("env",))


def plot(table: list[dict], path: Path):
    """Relative gain of BOOTS over the policy vs k, one panel per env (model, oracle)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from boots_trl.experiments.ablation import METHOD_COLOURS

    envs = list(dict.fromkeys(r["env"] for r in table))
    figure, axes = plt.subplots(1, len(envs), figsize=(3.6 * len(envs), 3.2), dpi=80)
    for axis, env in zip([axes] if len(envs) == 1 else axes, envs, strict=True):
        for variant in ("model", "oracle"):
            rows = [
                r
                for r in table
                if r["env"] == env and r["variant"] == variant and r.get("gain") is not None
            ]
            if rows:
                ks = [r["k"] for r in rows]
                gains = [100 * r["gain"] for r in rows]
                errors = [
                    [100 * (r["gain"] - r["gain_low"]) for r in rows],
                    [100 * (r["gain_high"] - r["gain"]) for r in rows],
                ]  # the paired 95% CI
                axis.errorbar(
                    ks, gains, yerr=errors, marker="o", capsize=3, label=variant,
                    color=METHOD_COLOURS[variant],
                )  # fmt: skip
        axis.axhline(0.0, color=METHOD_COLOURS["policy"], lw=1)
        axis.set_title(env)
        axis.set_xlabel("planning horizon k")
        axis.set_ylabel("BOOTS gain over policy (%), 95% CI")
        axis.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path)
    return figure


def write_summary(cfg: SweepConfig, table: list[dict], train_results: list[dict]) -> None:
    """``table.md``, ``results.json``, ``sweep.png`` and ``tb/summary`` under the sweep dir."""
    import matplotlib.pyplot as plt
    from torchrl.record.loggers import TensorboardLogger

    sweep_dir = Path(cfg.sweep_dir)
    payload = {"config": config_to_dict(cfg), "table": table, "training": train_results}
    write_atomic(sweep_dir / "results.json", json.dumps(payload, indent=1))
    write_atomic(sweep_dir / "table.md", markdown_table(table))
    logger = TensorboardLogger(exp_name="summary", log_dir=str(sweep_dir / "tb"))
    # the config as text, no hparams: the trials' runs declare the metrics (a run without
    # metrics found first would set the HPARAMS dashboard's columns for the whole logdir)
    logger.experiment.add_text("config", config_markdown(cfg, "sweep"), 0)
    logger.experiment.add_text("sweep/table", markdown_table(table), 0)
    if table:
        figure = plot(table, sweep_dir / "sweep.png")
        logger.experiment.add_figure("figures/sweep", figure, global_step=0)
        plt.close(figure)
    logger.experiment.flush()


def sweep_result(cfg: SweepConfig, start: float, **parts: object) -> dict:
    """What :func:`run` returns: table, training results, skipped trials, seconds, config."""
    result = {"table": [], "training": [], "skipped": [], **parts}
    return {**result, "seconds": time.perf_counter() - start, "config": dataclasses.asdict(cfg)}


def run(cfg: SweepConfig, configs_root: str | Path, trainable: Callable | None = None) -> dict:
    """The whole sweep: train every (env, seed) on Ray, ablate each run, merge; the summary.

    ``trainable`` replaces the Ray Tune function (tests wrap it to kill a worker mid-trial).
    """
    cfg = validate(cfg)
    start = time.perf_counter()
    configs_root = Path(configs_root).resolve()
    train_specs = training_trials(cfg, configs_root)
    ablation_specs = ablation_trials(cfg, configs_root, train_specs) if cfg.ablation else []
    train_configs = check_trial_configs(train_specs, ablation_specs, here=not cfg.dry_run)
    if cfg.dry_run:
        for spec, trial in zip(train_specs, train_configs, strict=True):
            print(
                f"{spec['name']}: {spec['recipe']} {' '.join(spec['overrides'])} "
                f"(device {trial.device})"
            )
        return sweep_result(cfg, start, trial_configs=train_configs)
    try:
        import ray
    except ImportError:
        raise ConfigError(
            'the sweep needs Ray: pip install -e ".[ray]" (an optional dependency)'
        ) from None
    Path(cfg.sweep_dir).mkdir(parents=True, exist_ok=True)
    skipped = [s["name"] for s in train_specs + ablation_specs if finished(s) is not None]
    if skipped:
        print(f"sweep: {len(skipped)} finished trial(s) skipped: {skipped}")
    pending = [s for s in train_specs + ablation_specs if finished(s) is None]
    started_here = bool(pending) and not ray.is_initialized()
    if started_here:
        ray.init(
            address=cfg.address or None,
            num_cpus=None if cfg.address or not cfg.num_cpus else cfg.num_cpus,
            include_dashboard=False,
            runtime_env={"env_vars": {"PYTHONUNBUFFERED": "1"}},
        )
    try:
        run_on_ray(cfg, [s for s in train_specs if finished(s) is None], "train", trainable)
        run_on_ray(cfg, [s for s in ablation_specs if finished(s) is None], "ablation", trainable)
    finally:
        if started_here:
            ray.shutdown()
    train_results = [finished(s) for s in train_specs]
    table = merge_ablations(cfg, ablation_specs) if cfg.ablation else []
    write_summary(cfg, table, train_results)
    print(markdown_table(table))
    return sweep_result(cfg, start, table=table, training=train_results, skipped=skipped)
