"""BOOTS ablations on trained SAC / MBSAC runs (`fig:oracle-planning`, `fig:oracle-planning-gain`,
`fig:ablation-horizon`).

Loads each run directory written by ``recipes/sac_boots.py`` or ``recipes/mbsac_boots.py``
(config.json + newest checkpoint), then evaluates from the same start states (the eval env is
reseeded with ``seed`` before every variant): the deterministic policy, and BOOTS with the
learned model and with the oracle dynamics (``OracleDynamics``) for every planning horizon k.
Reports the mean and std over runs of the return and of the per-run relative gain
``(BOOTS - policy) / |policy|``, as the paper's figures do; writes results.json, table.md, a
PNG and TensorBoard scalars under ``out_dir``.

    python recipes/boots_ablation.py runs=[outputs/sac_hc_s0,outputs/sac_hc_s1] \\
        horizons=[1,2,4,8,16] dynamics=[model,oracle] max_steps=200

TensorBoard: one run per evaluated training run, ``<out_dir>/tb/<Env>__<recipe>__s<seed>``
(:func:`tensorboard_run`), whose x axis is the planning horizon k: ``ablation/model_return``,
``ablation/oracle_return``, ``ablation/model_gain``, ``ablation/oracle_gain`` (fractions) and
``ablation/ms_per_action_<dynamics>`` at step k, ``ablation/policy_return`` at k = 0 and, as a
reference line, at every k; the CUSTOM SCALARS page draws them in three charts
(:data:`ABLATION_LAYOUT`). ``<out_dir>/tb/summary`` holds the table, the model-error table
and the figure.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import torch
from tensordict import TensorDict
from torchrl.envs import EnvBase, ExplorationType, set_exploration_type
from torchrl.record.loggers import TensorboardLogger

from boots_trl import keys, stats
from boots_trl.compat import ABLATION_KIND, stamp
from boots_trl.config import (
    ConfigError,
    config_markdown,
    config_to_dict,
    dotlist_overrides,
    keep_aside,
    log_hparams,
    report_to_stderr,
)
from boots_trl.experiments.ablation_config import (  # noqa: F401 (exported here too)
    DYNAMICS,
    RESUME_FREE_KEYS,
    AblationConfig,
    merged_planner,
    planner_overrides,
    read_results,
    row_env,
    validate,
)
from boots_trl.experiments.markdown import table
from boots_trl.models import (
    fit_with_config,
    make_dynamics_model,
    make_model_optimizer,
    open_loop_errors,
)
from boots_trl.planners import BootsPlanner
from boots_trl.planners.config import PlannerConfig
from boots_trl.provenance import provenance
from boots_trl.seeding import seed_globals
from boots_trl.training.algorithms import load_run
from boots_trl.training.boots_eval import make_boots_planner, oracle_next_observation
from boots_trl.training.config import EvalConfig
from boots_trl.training.loop import quiet_torchrl
from boots_trl.training.paired import (
    Variant,
    mean_return,
    ms_per_action,
    paired_episodes,
    paired_statistics,
    returns_of,
    start_seeds,
)
from boots_trl.training.records import AblationRow, EpisodeRecord, RowSetup
from boots_trl.training.run import OnlineRun
from boots_trl.training.run_dir import read_config_json, write_atomic

METHOD_COLOURS = {"policy": "tab:grey", "model": "tab:blue", "oracle": "tab:orange"}
GAIN_KEYS = ("gain", "gain_low", "gain_high")
GAIN_LINEAR_LIMIT = 200.0  # % : a gain panel beyond this turns symlog (a policy near 0, or
# BOOTS several times above it)
# TensorBoard's CUSTOM SCALARS page for an evaluated run (x axis: the planning horizon k)
ABLATION_LAYOUT = {
    "ablation (x axis: planning horizon k)": {
        "return against k: policy, BOOTS (model), BOOTS (oracle)": [
            "Multiline",
            ["^ablation/policy_return$", "^ablation/model_return$", "^ablation/oracle_return$"],
        ],
        "BOOTS gain over the policy against k (fraction: 0.1 = +10%)": [
            "Multiline",
            ["^ablation/model_gain$", "^ablation/oracle_gain$"],
        ],
        "ms per planned action against k": [
            "Multiline",
            ["^ablation/ms_per_action_model$", "^ablation/ms_per_action_oracle$"],
        ],
    }
}
# the columns the HPARAMS page opens with: which run was evaluated, at which checkpoint
FIRST_HPARAMS = ("env", "trained_by", "seed", "frames", "run")
ALGORITHM_NAMES = {"sac_boots": "SAC", "mbsac_boots": "MBSAC", "mbpo_boots": "MBPO"}


def earlier_results(cfg: AblationConfig) -> dict:
    """The rows, model errors and fits of the ablation already in ``out_dir`` that ``cfg``
    resumes (empty when there is none); ``ConfigError`` if it was run with other settings."""
    path = Path(cfg.out_dir) / "results.json"
    empty: dict = {"rows": [], "model_errors": [], "model_fits": [], "plan_errors": []}
    if cfg.merge or not path.is_file():
        return empty
    if not cfg.resume:
        kept = keep_aside(path)
        report_to_stderr(f"resume=false: the earlier results in {cfg.out_dir} kept as {kept.name}")
        return empty
    payload = read_results(path, f"out_dir={cfg.out_dir} (resume=true)")
    before = dict(payload.get("config", {}))
    now = json.loads(json.dumps(config_to_dict(cfg)))
    before["planner"] = dotlist_overrides(PlannerConfig, before.get("planner", []), "planner")
    now["planner"] = planner_overrides(cfg)
    # a key an older results.json lacks held its default then
    defaults = json.loads(json.dumps(config_to_dict(AblationConfig())))
    changed = {
        k: (before.get(k, defaults.get(k)), v) for k, v in now.items() if k not in RESUME_FREE_KEYS
    }
    changed = {k: pair for k, pair in changed.items() if pair[0] != pair[1]}
    if changed:
        listed = ", ".join(f"{k}: {a!r} -> {b!r}" for k, (a, b) in sorted(changed.items()))
        raise ConfigError(
            f"out_dir={cfg.out_dir} holds an ablation with other settings ({listed}); resuming "
            "would mix them: pick another out_dir, or resume=false to start afresh there"
        )
    earlier = dict(payload.get("provenance", {}))  # the commands behind the kept cells
    resumed_from = [*earlier.pop("resumed_from", []), earlier] if earlier else []
    stored = {key: payload.get(key, []) for key in empty}
    stored["rows"] = [AblationRow.from_dict(row) for row in stored["rows"]]
    return {**stored, "resumed_from": resumed_from}


def mean(values: list[float]) -> float:
    """The plain mean."""
    return sum(values) / len(values)


def state_scale(observations: torch.Tensor) -> torch.Tensor:
    """Per-dim std of ``observations``, floored at 1% of its mean over dims (entries that are
    constant along an episode, e.g. Ant's contact forces, would otherwise read as 1e5 units)."""
    std = observations.std(0)
    return std.clamp_min(max(1e-2 * float(std.mean()), 1e-6))


def trajectory_errors(cfg: AblationConfig, env, actor, models: dict, name: str) -> list[dict]:
    """Open-loop h-step errors of each of ``models`` along one deterministic-policy episode."""
    from boots_trl.envs import reward_fn

    env.set_seed(cfg.seed)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        episode = env.rollout(cfg.max_steps, actor, break_when_any_done=True)
    obs = episode.get(keys.OBSERVATION)
    observations = torch.cat([obs, episode.get((keys.NEXT, keys.OBSERVATION))[-1:]], 0)
    horizons = [h for h in cfg.horizons if h <= obs.shape[0]]
    if not horizons:
        return []
    errors = []
    for variant, dynamics in models.items():
        errors += [
            {"variant": variant, **e}
            for e in open_loop_errors(
                dynamics,
                reward_fn(name),
                observations,
                episode.get(keys.ACTION),
                episode.get((keys.NEXT, keys.REWARD)),
                horizons,
                state_scale=state_scale(observations),
            )
        ]
    return errors


def policy_states(cfg: AblationConfig, env, actor, count: int = 32) -> torch.Tensor:
    """Up to ``count`` evenly spaced states of one deterministic-policy episode."""
    env.set_seed(cfg.seed)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        obs = env.rollout(cfg.max_steps, actor, break_when_any_done=True).get(keys.OBSERVATION)
    return obs[torch.linspace(0, len(obs) - 1, min(count, len(obs))).round().long().unique()]


@torch.no_grad()
def compare_plans(model_planner, oracle_planner, states: torch.Tensor) -> dict:
    """Does BOOTS pick model errors that flatter it (`equ:boots-q`)? The model planner's
    executed candidate and the policy's own (zero-noise) candidate from each of ``states``,
    scored through the model and through the oracle: the planned gain the model promises
    (plan - policy, model) against the one the true dynamics give (plan - policy, oracle);
    their difference is the flattery. Means over the states."""
    model_planner.record_plan = True
    steps = torch.zeros(len(states), 1, dtype=torch.long, device=states.device)
    model_planner(TensorDict({keys.OBSERVATION: states, keys.STEP_COUNT: steps}, [len(states)]))
    plan = model_planner.last_plan
    candidates = torch.stack([plan, torch.zeros_like(plan)], 1)  # the plan, the policy's own
    model = model_planner.score_candidates(states, candidates)
    oracle = oracle_planner.score_candidates(states, candidates)
    promised, delivered = model[:, 0] - model[:, 1], oracle[:, 0] - oracle[:, 1]
    return {
        "states": len(states),
        "model_plan": float(model[:, 0].mean()),
        "model_policy": float(model[:, 1].mean()),
        "oracle_plan": float(oracle[:, 0].mean()),
        "oracle_policy": float(oracle[:, 1].mean()),
        "promised_gain": float(promised.mean()),
        "delivered_gain": float(delivered.mean()),
        "flattery": float((promised - delivered).mean()),
        "plan_error": float((model[:, 0] - oracle[:, 0]).mean()),
        "policy_error": float((model[:, 1] - oracle[:, 1]).mean()),
    }


def plan_error_means(plans: list[dict]) -> list[dict]:
    """Per k (ascending): the plan errors' float fields, mean over runs, with ``k``, ``runs``
    and ``states``."""
    out = []
    for k in sorted({p["k"] for p in plans}):
        picked = [p for p in plans if p["k"] == k]
        m = {key: mean([p[key] for p in picked])
             for key in picked[0] if isinstance(picked[0][key], float)}  # fmt: skip
        out.append({**m, "k": k, "runs": len(picked), "states": picked[0]["states"]})
    return out


def plan_table(plans: list[dict]) -> str:
    """The plan errors (mean over runs) as a markdown table."""
    rows = []
    for m in plan_error_means(plans):
        rows.append([
            m["k"], f"{m['runs']} x {m['states']}",
            f"{m['model_plan']:.1f} / {m['oracle_plan']:.1f}",
            f"{m['model_policy']:.1f} / {m['oracle_policy']:.1f}",
            f"{m['promised_gain']:+.1f} / {m['delivered_gain']:+.1f}", f"{m['flattery']:+.1f}",
        ])  # fmt: skip
    header = [
        "k",
        "runs x states",
        "objective of the plan: model / oracle",
        "of the policy's actions: model / oracle",
        "gain promised / delivered",
        "flattery",
    ]
    return table(header, rows).rstrip("\n")  # fmt: skip


def planning_model(cfg: AblationConfig, run) -> tuple[torch.nn.Module, dict]:
    """The learned model BOOTS plans with: the run's (refit ``refit_steps`` steps), or a
    fresh ``model_kind`` model fit on the run's replay buffer; and its fit statistics."""
    model, optimizer, model_cfg = run.model, run.model_optimizer, run.cfg.model
    if cfg.model_kind:
        model_cfg = dataclasses.replace(model_cfg, kind=cfg.model_kind)
        obs_dim = int(run.env.observation_spec[keys.OBSERVATION].shape[-1])
        act_dim = int(run.env.full_action_spec_unbatched[keys.ACTION].shape[-1])
        model = make_dynamics_model(model_cfg, obs_dim, act_dim).to(run.env.device)
        optimizer = make_model_optimizer(model, model_cfg)
    if run.bundle is not None:  # no replay buffer: validate() refused refit_steps / model_kind
        return model.eval(), {"val_mse": float("nan"), "train_loss": float("nan")}
    fit = fit_with_config(model, run.buffer, cfg.refit_steps, model_cfg, optimizer)
    return model.eval(), fit  # 0 refit steps: only the held-out error of the saved model


def model_fit_line(model_kind: str, refit_steps: int, fit: dict, from_bundle: bool) -> str:
    """The console's line on the planning model: its held-out error where one was measured,
    else why there is none (a bundle holds no replay; a replay with no held-out part)."""
    head = f"{model_kind} model after {refit_steps} refit steps"
    if from_bundle:
        return f"{model_kind} model as shipped in the bundle (no replay to validate it on)"
    if math.isnan(fit["val_mse"]):
        return f"{head}: no held-out transitions to validate on"
    return f"{head}: val MSE {fit['val_mse']:.4g}"


def run_identity(run) -> str:
    """``<env>-<recipe>-seed<seed>``: what a training run is (rows and titles name it)."""
    return f"{run.env_name}-{run.recipe}-seed{run.cfg.seed}"


def tensorboard_run(run, run_dir: str) -> str:
    """A run's TensorBoard name under ``<out_dir>/tb``: ``<Env>__<recipe>__s<seed>`` (the
    training run's name, and its default folder), ``<Env>__<recipe>__s<seed>__<folder>`` when
    its folder is named otherwise, so two run directories (``validate`` refuses shared folder
    names) never merge into one TensorBoard run, even with the same env and seed."""
    name = f"{run.env_name}__{run.recipe}__s{run.cfg.seed}"
    folder = Path(run_dir).name
    return name if folder == name else f"{name}__{folder}"


def ablation_metrics(cfg: AblationConfig) -> tuple[str, ...]:
    """The ``ablation/*`` tags an evaluated run's TensorBoard run writes (its hparams metrics:
    the HPARAMS page shows each tag's value at the largest k)."""
    cells = [f"{d}_{what}" for d in cfg.dynamics for what in ("return", "gain")]
    return ("ablation/policy_return", *(f"ablation/{cell}" for cell in cells))


def ablation_hparams(
    cfg: AblationConfig, run, run_dir: str, eval_cfg
) -> dict[str, int | float | str | bool]:
    """What an evaluated run is (env, algorithm, seed, folder) and how BOOTS plans on it."""
    return {
        "recipe": "boots_ablation",
        "trained_by": run.recipe,
        "env": run.env_name,
        "seed": run.cfg.seed,
        "frames": int(run.state.frames),  # the evaluated checkpoint's env steps
        "run": Path(run_dir).name,
        "horizons": str(list(cfg.horizons)),
        "episodes": cfg.episodes,
        "max_steps": cfg.max_steps,
        "model_kind": cfg.model_kind or run.cfg.model.kind,
        "refit_steps": cfg.refit_steps,
        "num_candidates": eval_cfg.planner.cem.num_candidates,
        "num_iterations": eval_cfg.planner.cem.num_iterations,
        "num_elites": eval_cfg.planner.cem.num_elites,
        "objective": eval_cfg.planner.objective,
        "method": eval_cfg.planner.method,
    }


def ablation_eval_config(cfg: AblationConfig, run_eval: EvalConfig, run_dir: str) -> EvalConfig:
    """The run's evaluation settings with the ablation's: its episode cap, ensemble use and
    ``planner`` overrides merged onto the run's planner, resolved for a SAC agent (so its
    ``"auto"`` choices are the values the rows record)."""
    planner = merged_planner(cfg, run_eval.planner, run_dir)
    return dataclasses.replace(
        run_eval,
        max_steps=cfg.max_steps,
        ensemble_planning=cfg.ensemble_planning or run_eval.ensemble_planning,
        planner=planner.resolve(discrete=False, has_policy=True),
    )


def at_horizon(eval_cfg: EvalConfig, k: int, **planner: object) -> EvalConfig:
    """``eval_cfg`` with the planner's horizon ``k`` (and any other ``planner`` settings)."""
    return dataclasses.replace(
        eval_cfg, planner=eval_cfg.planner.with_overrides(horizon=k, **planner)
    )


def figure_title(rows: Sequence[AblationRow | Mapping], detail: str) -> str:
    """``BOOTS-SAC on HalfCheetah: <detail>``: the algorithms and envs of ``rows``."""
    pairs = set()
    for row in map(AblationRow.parse, rows):
        if row.setup.identity is not None:
            env, recipe = row.setup.identity.rsplit("-seed", 1)[0].split("-", 1)
            pairs.add((ALGORITHM_NAMES.get(recipe, recipe), env))
    what = "; ".join(f"BOOTS-{algorithm} on {env}" for algorithm, env in sorted(pairs))
    return f"{what or 'BOOTS on saved runs'}: {detail}"


def agent_path(bundle: Path) -> str:
    """A bundle's path as rows record it: relative to the current folder (the repository's
    root, where the recipes run) when it lies below it, else absolute."""
    bundle = Path(bundle).resolve()
    try:
        return bundle.relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return bundle.as_posix()


def run_label(cfg: AblationConfig, run_dir: str) -> str:
    """The rows' ``run``: the folder's name, ``@<frames>`` for a chosen checkpoint."""
    label = Path(run_dir).name
    return f"{label}@{cfg.checkpoint_frames}" if cfg.checkpoint_frames else label


def row_setup(cfg: AblationConfig, run, label: str, eval_cfg: EvalConfig) -> RowSetup:
    """The fields every row of one evaluated run shares: which run, and how BOOTS plans."""
    planner = eval_cfg.planner
    cem = planner.cem  # the search each row was measured with
    setup = RowSetup(
        run=label,
        identity=run_identity(run),
        recipe=run.recipe,
        agent=agent_path(run.bundle) if run.bundle is not None else None,
        frames=int(run.state.frames),
        model_kind=cfg.model_kind or run.cfg.model.kind,
        ensemble_planning=eval_cfg.ensemble_planning,
        method=planner.method,
        action_init=cem.action_init,
        autocast=planner.autocast or "float32",
        compile=planner.compile,
        keep_elites=cem.keep_elites,
        num_candidates=cem.num_candidates,
        num_iterations=cem.num_iterations,
        num_elites=cem.num_elites,
        init_std=cem.init_std,
        num_episodes=cfg.episodes,
        max_steps=cfg.max_steps,
    )
    if eval_cfg.ensemble_planning != "mean" and setup.model_kind != "ensemble":
        raise ConfigError(
            f"ensemble_planning={eval_cfg.ensemble_planning!r} needs an ensemble: the run's "
            f"model is {setup.model_kind!r} (model_kind=ensemble fits one, with refit_steps)"
        )
    return setup


@dataclasses.dataclass(frozen=True)
class RunEvaluation:
    """One training run under evaluation: what each of its cells is measured with and
    where its rows go (``results``, saved after each cell)."""

    cfg: AblationConfig
    run: OnlineRun
    env: EnvBase  # the evaluation env, capped at ``cfg.max_steps``
    eval_cfg: EvalConfig  # the run's evaluation settings with the ablation's
    setup: RowSetup
    logger: TensorboardLogger
    results: AblationResults

    def planner(self, dynamics, eval_cfg: EvalConfig) -> BootsPlanner:
        """BOOTS over the run's agent through ``dynamics`` with ``eval_cfg``'s planner."""
        run = self.run
        return make_boots_planner(
            run.env_name, self.env, run.agent, dynamics, eval_cfg, run.cfg.sac.gamma, self.cfg.seed
        )

    def play(self, name: str, policy: Variant, seeds: list[int]) -> list[EpisodeRecord]:
        """``policy``'s episodes from ``seeds``, each with the env's breakdown."""
        from boots_trl.envs import episode_breakdown

        return paired_episodes(
            self.env, {name: policy}, seeds, self.cfg.max_steps,
            breakdown=episode_breakdown(self.run.env_name),
        )[name]  # fmt: skip


def policy_cell(evaluation: RunEvaluation, done: dict) -> list[EpisodeRecord]:
    """The deterministic policy's episodes from the seeded starts (a resumed cell's, or new,
    added to the results)."""
    cfg, setup = evaluation.cfg, evaluation.setup
    if (setup.run, "policy", 0) in done:
        return list(done[setup.run, "policy", 0].episodes)
    seeds = start_seeds(cfg.seed, cfg.episodes)
    episodes = evaluation.play("policy", Variant(evaluation.run.agent.actor), seeds)
    evaluation.results.rows.append(AblationRow(setup, "policy", 0, episodes, mean_return(episodes)))
    for k in (0, *cfg.horizons):  # k = 0, and a reference line in the charts against k
        evaluation.logger.log_scalar("ablation/policy_return", mean_return(episodes), k)
    return episodes


def plan_error_rows(evaluation: RunEvaluation, model, oracle) -> list[dict]:
    """Per k: the executed candidate and the policy's own actions through model and oracle
    (:func:`compare_plans`, ``plan_errors=true``)."""
    cfg, eval_cfg, setup = evaluation.cfg, evaluation.eval_cfg, evaluation.setup
    if eval_cfg.planner.method != "cem_noise":
        raise ConfigError(
            f"plan_errors=true needs cem_noise; {setup.run} plans with {eval_cfg.planner.method}"
        )
    states = policy_states(cfg, evaluation.env, evaluation.run.agent.actor)
    out = []
    for k in cfg.horizons:
        settings = at_horizon(eval_cfg, k, compile=False)
        planners = [evaluation.planner(dynamics, settings) for dynamics in (model, oracle)]
        out.append({**setup.to_dict(), "k": k, **compare_plans(*planners, states)})
    return out


def evaluate_run(cfg: AblationConfig, run_dir: str, results: AblationResults) -> None:
    """Policy, model errors, then BOOTS for every (dynamics, k) of one run: adds to
    ``results`` the rows of the cells it does not hold yet (those of a resumed ablation are
    kept), the run's model fit and errors (replacing earlier ones) and, with
    ``plan_errors=true``, its plan errors; saves after each cell."""
    from boots_trl.envs import OracleDynamics, make_mujoco_env

    label = run_label(cfg, run_dir)
    done = {row.cell(): row for row in results.rows if row.setup.run == label}
    wanted = [(label, "policy", 0)] + [(label, d, k) for d in cfg.dynamics for k in cfg.horizons]
    missing = [cell for cell in wanted if cell not in done]
    if not missing:
        print(f"[{label}] all {len(wanted)} cells done earlier (resume): skipped", flush=True)
        return
    if done:
        print(f"[{label}] resuming: {len(done)} cell(s) done earlier, {len(missing)} to go")
    run = load_run(run_dir, cfg.device or None, cfg.checkpoint_frames or None)
    logger = TensorboardLogger(
        exp_name=tensorboard_run(run, run_dir), log_dir=str(Path(cfg.out_dir) / "tb")
    )
    eval_cfg = ablation_eval_config(cfg, run.cfg.eval, run_dir)
    params = ablation_hparams(cfg, run, run_dir, eval_cfg)
    log_hparams(logger, params, ablation_metrics(cfg), first=FIRST_HPARAMS)
    logger.experiment.add_custom_scalars(ABLATION_LAYOUT)
    env = make_mujoco_env(
        run.env_name, sim_state=False, max_episode_steps=cfg.max_steps, device=run.env.device
    )
    setup = row_setup(cfg, run, label, eval_cfg)
    evaluation = RunEvaluation(cfg, run, env, eval_cfg, setup, logger, results)
    seed_globals(cfg.seed)  # the refit, so a resumed ablation plans with the same model
    model, fit = planning_model(cfg, run)
    results.set_model_fit(setup, {"refit_steps": cfg.refit_steps, **fit})  # errors: below
    line = model_fit_line(setup.model_kind, cfg.refit_steps, fit, run.bundle is not None)
    print(f"[{label}] {line}")
    policy_episodes = policy_cell(evaluation, done)
    print(f"[{label}] policy {mean_return(policy_episodes):.1f}", flush=True)
    oracle = OracleDynamics(run.env_name, sim_state_key=None, num_threads=1)
    oracle = oracle_next_observation(oracle)
    models = {d: model if d == "model" else oracle for d in cfg.dynamics}
    errors = trajectory_errors(cfg, env, run.agent.actor, models, run.env_name)
    results.model_errors.extend({**setup.to_dict(), **e} for e in errors)
    if cfg.plan_errors and not any(p["run"] == label for p in results.plan_errors):
        results.plan_errors.extend(plan_error_rows(evaluation, model, oracle))
        results.save(cfg)
    for dynamics_name, dynamics in models.items():
        horizons = [k for k in cfg.horizons if (label, dynamics_name, k) not in done]
        sweep_horizons(evaluation, dynamics_name, dynamics, policy_episodes, horizons)
    logger.experiment.flush()


def sweep_horizons(
    evaluation: RunEvaluation,
    dynamics_name: str,
    dynamics,
    policy_episodes: list[EpisodeRecord],
    horizons: list[int],
) -> None:
    """BOOTS through ``dynamics`` (``dynamics_name``: the rows' variant) for every k of
    ``horizons`` from the starts of ``policy_episodes``, paired with them: one row per k added
    to the results, which are saved after each."""
    cfg, logger = evaluation.cfg, evaluation.logger
    setup = evaluation.setup  # the oracle plans eagerly: its rows record compile=false
    setup = dataclasses.replace(setup, compile=setup.compile and dynamics_name == "model")
    seeds = [e.start_seed for e in policy_episodes]
    policy_return = mean_return(policy_episodes)
    gain_defined = stats.gain_is_defined([[e.episode_return for e in policy_episodes]])
    for k in horizons:
        planner = evaluation.planner(dynamics, at_horizon(evaluation.eval_cfg, k))
        episodes = evaluation.play(dynamics_name, Variant(planner, ExplorationType.RANDOM), seeds)
        value, ms = mean_return(episodes), ms_per_action(episodes)
        # none over a policy whose mean is within noise of zero: no ratio
        gain = stats.relative_gain(value, policy_return) if gain_defined else None
        evaluation.results.rows.append(
            AblationRow(setup, dynamics_name, k, episodes, value, gain, ms)
        )
        # step k: one line against the horizon per quantity (the checkpoint: hparams "frames")
        logger.log_scalar(f"ablation/{dynamics_name}_return", value, k)
        if gain is not None:
            logger.log_scalar(f"ablation/{dynamics_name}_gain", gain, k)
        logger.log_scalar(f"ablation/ms_per_action_{dynamics_name}", ms, k)
        print(
            f"[{setup.run}] {dynamics_name} k={k}: {value:.1f} (policy {policy_return:.1f}, "
            f"BOOTS - policy {value - policy_return:+.1f}, relative gain {format_gain(gain)}), "
            f"{ms:.0f} ms/action",
            flush=True,
        )
        evaluation.results.save(cfg)


def pooling_note(rows: Sequence[AblationRow]) -> str:
    """A line saying what the table pools when its rows span several envs or checkpoints
    (``pool=true``), else ``""``."""
    envs = sorted({r.setup.env for r in rows if r.setup.env is not None})
    frames = sorted({r.setup.frames for r in rows if r.setup.frames is not None})
    parts = [f"envs {', '.join(envs)}"] if len(envs) > 1 else []
    parts += [f"checkpoints at {', '.join(map(str, frames))} env steps"] if len(frames) > 1 else []
    return f"Pooled (pool=true): {'; '.join(parts)} in each row.\n\n" if parts else ""


def row_episodes(row: AblationRow) -> list[EpisodeRecord]:
    """A row's episode records (a row written before rows kept them: its mean as one)."""
    if row.episodes:
        return list(row.episodes)
    return [EpisodeRecord(start_seed=-1, episode_return=row.mean_return, length=0)]


def summarise(rows: Sequence[AblationRow | Mapping]) -> list[dict]:
    """Per (dynamics, k) over runs: the return and, paired with each run's policy episodes
    from the same starts, BOOTS - policy, the relative gain (ratio of means) and
    P(BOOTS > policy), each with a 95% stratified-bootstrap CI (strata: runs). ``rows``:
    rows, or their JSON form (a data file's, as read)."""
    rows = [AblationRow.parse(row) for row in rows]
    policy: dict[tuple, list[EpisodeRecord]] = {}
    for row in rows:  # one policy per run and checkpoint (merged jobs of a run each evaluated it)
        if row.is_policy:
            policy.setdefault((row.setup.run, row.setup.frames), row_episodes(row))
    out = []
    if policy:
        arm = [[e.episode_return for e in episodes] for episodes in policy.values()]
        out.append(summary_row("policy", 0, arm, None))
    for variant, k in sorted({(r.variant, r.k) for r in rows if not r.is_policy}):
        arm, base = paired_arms([r for r in rows if r.variant == variant and r.k == k], policy)
        out.append(summary_row(variant, k, arm, base))
    return out


def paired_arms(
    rows: Sequence[AblationRow], control: Mapping[tuple, list[EpisodeRecord]]
) -> tuple[list[list[float]], list[list[float]]]:
    """One list of returns per row and, in the same start-seed order, the control's episodes
    of the row's (run, checkpoint): the strata of a paired comparison."""
    arm, base = [], []
    for row in rows:
        episodes = row_episodes(row)
        seeds = [e.start_seed for e in episodes]
        arm.append(returns_of(episodes, seeds))
        base.append(returns_of(control[row.setup.run, row.setup.frames], seeds))
    return arm, base


def against_horizon(
    rows: Sequence[AblationRow | Mapping], reference_k: int = 4, variant: str = "model"
) -> list[dict]:
    """`fig:ablation-horizon` as a paired comparison: per k of ``variant`` other than
    ``reference_k``, BOOTS at k minus BOOTS at ``reference_k`` from the same runs and start
    states (:func:`~boots_trl.training.paired.paired_statistics`; the relative gain is over
    BOOTS at ``reference_k``); ``[]`` when ``reference_k`` was not evaluated."""
    rows = [AblationRow.parse(row) for row in rows]
    reference = {(r.setup.run, r.setup.frames): row_episodes(r) for r in rows
                 if r.variant == variant and r.k == reference_k}  # fmt: skip
    out = []
    for k in sorted({r.k for r in rows if r.variant == variant and r.k != reference_k}):
        at_k = [r for r in rows if r.variant == variant and r.k == k
                and (r.setup.run, r.setup.frames) in reference]  # fmt: skip
        arm, base = paired_arms(at_k, reference)
        if arm:
            out.append({"k": k, "reference_k": reference_k, **paired_statistics(arm, base)})
    return out


def summary_row(variant: str, k: int, arm: list[list[float]], base: list[list[float]] | None):
    """One summary row (flat numbers for the JSON file and the tables)."""
    return {"variant": variant, "k": k, **paired_statistics(arm, base)}


def format_ci(value: float, low: float, high: float, digits: int = 0, percent: bool = False) -> str:
    """``value [low, high]`` (as percentages when ``percent``)."""
    scale, unit = (100.0, "%") if percent else (1.0, "")
    return (
        f"{scale * value:+.{digits}f}{unit} [{scale * low:+.{digits}f}, {scale * high:+.{digits}f}]"
        if percent
        else f"{value:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"
    )


NO_GAIN = "n/a (policy within noise of 0)"  # a relative gain over a mean of ~0 says nothing


def format_gain(gain: float | None) -> str:
    """A relative gain (a fraction) as the tables print it: ``+39.7%``, or why there is none."""
    return NO_GAIN if gain is None else f"{100 * gain:+.1f}%"


def gain_cell(s: dict) -> str:
    """The relative gain with its start-state CI, or why there is none."""
    if s.get("gain") is None:
        return NO_GAIN
    return format_ci(s["gain"], s["gain_low"], s["gain_high"], 1, percent=True)


def seeds_cell(s: dict) -> str:
    """``k of n`` seeds on which BOOTS beat the policy, and the run-level CI of BOOTS - policy
    (rliable's bootstrap over runs) where there are enough runs."""
    if "seeds_improved" not in s:
        return "-"
    text = f"{s['seeds_improved']} of {s['seeds']}"
    if "run_difference_low" in s:
        text += f"; [{s['run_difference_low']:+.0f}, {s['run_difference_high']:+.0f}]"
    return text


def markdown_table(summary: list[dict], group_columns: tuple[str, ...] = ()) -> str:
    """The summary as a markdown table (``group_columns`` first, e.g. the sweep's ``env``).

    CIs in brackets are start-state intervals (runs fixed); the seeds column gives on how many
    seeds BOOTS beat the policy and, with 3 or more runs, the run-level CI of the difference."""
    header = [*group_columns, "variant", "k", "n (runs x starts)", "return, mean [95% CI]",
              "BOOTS - policy [95% CI]", "relative gain [95% CI]", "P(BOOTS > policy)",
              "BOOTS better on seeds; run-level 95% CI"]  # fmt: skip
    rows = []
    for s in summary:
        n = f"{s['runs']} x {s['episodes'] // max(s['runs'], 1)}"
        ret = format_ci(s["return_mean"], s["return_low"], s["return_high"])
        if "difference" in s:
            diff = format_ci(s["difference"], s["difference_low"], s["difference_high"])
            gain, better = gain_cell(s), f"{s['p_improvement']:.2f}"
        else:
            diff = gain = better = "-"
        rows.append([*(s[c] for c in group_columns), s["variant"], s["k"], n, ret, diff, gain,
                     better, seeds_cell(s)])  # fmt: skip
    return table(header, rows)


def errors_table(errors: list[dict]) -> str:
    """Open-loop model errors (mean over runs) as a markdown table."""
    header = ["dynamics", "h", "runs", "state RMS error (per-dim std units)",
              "h-step reward-sum MAE", "mean abs h-step reward sum"]  # fmt: skip
    rows = []
    for variant, h in sorted({(e["variant"], e["h"]) for e in errors}):
        picked = [e for e in errors if e["variant"] == variant and e["h"] == h]
        state = mean([e["state_rms"] for e in picked])
        reward = mean([e["reward_sum_mae"] for e in picked])
        true = mean([e["true_reward_sum_mean_abs"] for e in picked])
        rows.append([variant, h, len(picked), f"{state:.3g}", f"{reward:.3g}", f"{true:.3g}"])
    return table(header, rows)


def plot(summary: list[dict], path: Path, title: str):
    """Return and relative gain against k, one line per dynamics, the policy as a dashed line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    if len({s["k"] for s in summary if s["variant"] != "policy"}) == 1:
        return plot_bars(summary, path, title)
    fig, (ax_ret, ax_gain) = plt.subplots(1, 2, figsize=(8, 3.2), dpi=90)
    for variant in DYNAMICS:
        picked = [s for s in summary if s["variant"] == variant]
        if not picked:
            continue
        ks = [s["k"] for s in picked]
        for ax, key, scale in ((ax_ret, "return", 1.0), (ax_gain, "gain", 100.0)):
            if key == "gain":  # a gain over a policy within noise of zero is not drawn
                picked = [s for s in picked if s.get("gain") is not None]
                ks = [s["k"] for s in picked]
            value = [scale * s[key if key == "gain" else "return_mean"] for s in picked]
            low = [scale * s[f"{key}_low"] for s in picked]
            high = [scale * s[f"{key}_high"] for s in picked]
            colour = METHOD_COLOURS[variant]
            ax.plot(ks, value, marker="o", color=colour, label=f"BOOTS, {variant}")
            ax.fill_between(ks, low, high, color=colour, alpha=0.2)
    policy = [s for s in summary if s["variant"] == "policy"]
    if policy:
        colour = METHOD_COLOURS["policy"]
        ax_ret.axhline(policy[0]["return_mean"], color=colour, ls="--", label="policy")
    ax_gain.axhline(0.0, color=METHOD_COLOURS["policy"], ls="--")
    gains = [100.0 * s[key] for s in summary if s.get("gain") is not None for key in GAIN_KEYS]
    gain_label = "relative gain (%), 95% CI"
    if not gains:  # every gain undefined: the policy's mean is within noise of 0
        ax_gain.text(0.5, 0.5, NO_GAIN, ha="center", va="center", transform=ax_gain.transAxes)
    elif max(abs(g) for g in gains) > GAIN_LINEAR_LIMIT:
        # a policy return near 0, or BOOTS far above it: keep +-100% linear, compress beyond
        ax_gain.set_yscale("symlog", linthresh=100.0)
        gain_label += "\n(symlog beyond +-100%)"
    ks = sorted({s["k"] for s in summary if s["variant"] != "policy"})
    for ax, ylabel in ((ax_ret, "return"), (ax_gain, gain_label)):
        if ax is ax_ret or gains:
            ax.set_xscale("log", base=2)
            ax.set_xticks(ks, [str(k) for k in ks])  # k = 1, 2, 4, not 2^0, 2^1, 2^2
            ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        ax.set_xlabel("planning horizon k")
        ax.set_ylabel(ylabel, fontsize=8)
    handles, labels = ax_ret.get_legend_handles_labels()  # below the panels, over no curve
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(path)
    return fig


def plot_bars(summary: list[dict], path: Path, title: str):
    """One horizon: the return of the policy and of each BOOTS variant, and BOOTS's relative
    gain, as bars with their 95% CIs (a line over one k would show nothing)."""
    import matplotlib.pyplot as plt

    fig, (ax_ret, ax_gain) = plt.subplots(1, 2, figsize=(8, 3.2), dpi=90)
    colours = METHOD_COLOURS
    names = [s["variant"] for s in summary]
    for index, s in enumerate(summary):
        error = [[s["return_mean"] - s["return_low"]], [s["return_high"] - s["return_mean"]]]
        ax_ret.bar(index, s["return_mean"], yerr=error, capsize=4, color=colours[s["variant"]])
    gains = [s for s in summary if s.get("gain") is not None]
    for index, s in enumerate(gains):
        error = [[100 * (s["gain"] - s["gain_low"])], [100 * (s["gain_high"] - s["gain"])]]
        ax_gain.bar(index, 100 * s["gain"], yerr=error, capsize=4, color=colours[s["variant"]])
    k = next(s["k"] for s in summary if s["variant"] != "policy")
    ax_ret.set_xticks(range(len(names)), [n if n == "policy" else f"BOOTS\n{n}" for n in names])
    ax_gain.set_xticks(range(len(gains)), [f"BOOTS\n{s['variant']}" for s in gains])
    ax_ret.set_ylabel("return, 95% CI")
    ax_gain.set_ylabel(f"gain over the policy (%), k = {k}")
    values = [100.0 * s[key] for s in gains for key in GAIN_KEYS]
    if values and max(abs(v) for v in values) > GAIN_LINEAR_LIMIT:
        ax_gain.set_yscale("symlog", linthresh=100.0)
        ax_gain.set_ylabel(f"gain over the policy (%), k = {k}\n(symlog beyond +-100%)")
    ax_gain.axhline(0.0, color="k", lw=1)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    return fig


@dataclasses.dataclass
class AblationResults:
    """What an ablation writes to ``results.json``: its rows, model errors and fits, plan
    errors, the evaluated runs' training configs and, for a merge, the merged provenances."""

    rows: list[AblationRow]
    model_errors: list[dict]
    model_fits: list[dict]
    plan_errors: list[dict]
    run_configs: dict = dataclasses.field(default_factory=dict)
    sources: list[dict] = dataclasses.field(default_factory=list)
    # a resumed ablation: the provenances of the earlier invocations whose cells it kept
    resumed_from: list[dict] = dataclasses.field(default_factory=list)
    # when this invocation began (the provenance's wall seconds count from here)
    started: float = dataclasses.field(default_factory=time.perf_counter)

    def set_model_fit(self, setup: RowSetup, fit: dict) -> None:
        """A run's model fit, replacing its earlier fit and model errors (recomputed)."""
        self.model_errors = [e for e in self.model_errors if e["run"] != setup.run]
        self.model_fits = [f for f in self.model_fits if f["run"] != setup.run]
        self.model_fits.append({**setup.to_dict(), **fit})

    def save(self, cfg: AblationConfig) -> None:
        """``results.json`` and ``table.md`` in ``cfg.out_dir``, written atomically."""
        summary = summarise(self.rows)
        rows = [row.to_dict() for row in self.rows]
        payload = stamp(
            {"config": config_to_dict(cfg), "rows": rows, "summary": summary}, ABLATION_KIND
        )
        payload["provenance"] = provenance(time.perf_counter() - self.started)
        if self.resumed_from:
            payload["provenance"]["resumed_from"] = self.resumed_from
        if self.sources:  # a merge: the evaluations it merged, each with its own provenance
            payload["provenance"]["sources"] = self.sources
        payload["run_configs"] = self.run_configs  # how each evaluated agent was trained
        payload["model_errors"], payload["model_fits"] = self.model_errors, self.model_fits
        payload["plan_errors"] = self.plan_errors
        out_dir = Path(cfg.out_dir)
        write_atomic(out_dir / "results.json", json.dumps(payload, indent=1))
        tables = [
            pooling_note(self.rows) + markdown_table(summary),
            errors_table(self.model_errors),
        ]
        tables += [plan_table(self.plan_errors)] if self.plan_errors else []
        write_atomic(out_dir / "table.md", "\n".join(tables))

    def merge(self, paths: tuple[str, ...]) -> set[tuple[int, int]]:
        """Add the results of earlier ``results.json`` files; returns their (episodes, cap)."""
        episode_settings = set()
        for path in paths:
            payload = read_results(path, "merge")
            provenance = payload.get("provenance", {"command": f"(no provenance in {path})"})
            # a merged file (a published data file, say): the evaluations it merged, one level
            self.sources.extend(provenance.get("sources") or [provenance])
            self.run_configs.update(payload.get("run_configs", {}))
            merged_cfg = payload.get("config", {})  # rows written before they carried these
            default = (merged_cfg.get("episodes"), merged_cfg.get("max_steps"))
            rows = [AblationRow.from_dict(row) for row in payload["rows"]]
            for row in rows:
                setup = row.setup
                has_cap = setup.max_steps is not None
                episode_settings.add((setup.num_episodes, setup.max_steps) if has_cap else default)
            # the policy of a run evaluated again from the same starts: the same episodes, once
            self.rows.extend(r for r in rows if not any(same_episodes(r, o) for o in self.rows))
            for kept, key in ((self.model_errors, "model_errors"), (self.model_fits, "model_fits"),
                              (self.plan_errors, "plan_errors")):  # fmt: skip
                kept.extend(e for e in payload.get(key, []) if e not in kept)  # each once
        return episode_settings


def same_episodes(a: AblationRow, b: AblationRow, rel: float = 1e-6) -> bool:
    """Whether two rows are one cell evaluated twice to the same result: run, checkpoint,
    variant, k and episode cap alike, the same start seeds with returns equal to ``rel``
    (a deterministic policy replayed; planner timings may differ)."""
    setups = [(r.setup.run, r.setup.frames, r.setup.max_steps, r.variant, r.k) for r in (a, b)]
    if setups[0] != setups[1] or not a.episodes or not b.episodes:
        return False
    mine = {e.start_seed: e.episode_return for e in a.episodes}
    theirs = {e.start_seed: e.episode_return for e in b.episodes}
    return mine.keys() == theirs.keys() and all(
        abs(mine[s] - theirs[s]) <= rel * max(1.0, abs(theirs[s])) for s in mine
    )


def run(cfg: AblationConfig) -> dict:
    """Evaluate every run (or merge earlier results), summarise, write the outputs. Returns
    the rows (in their JSON form, as results.json holds them), the summary, the figure's
    title and the seconds taken."""
    cfg = validate(cfg)
    torch.set_num_threads(cfg.threads)
    quiet_torchrl()
    Path(cfg.out_dir).mkdir(parents=True, exist_ok=True)
    from boots_trl.envs.mujoco_log import set_mujoco_log_dir

    set_mujoco_log_dir(cfg.out_dir)  # MuJoCo's warnings, if any, next to the results
    results = AblationResults(**earlier_results(cfg))
    if cfg.merge:
        episode_settings = results.merge(cfg.merge)
        kept = keep_aside(Path(cfg.out_dir) / "results.json")  # read above if merged too
        if kept is not None:
            report_to_stderr(f"merge: the earlier results in {cfg.out_dir} kept as {kept.name}")
    else:
        results.run_configs = {
            Path(r).name: read_config_json(Path(r) / "config.json") for r in cfg.runs
        }
        for run_dir in cfg.runs:
            evaluate_run(cfg, run_dir, results)
        episode_settings = {(cfg.episodes, cfg.max_steps)}
    results.save(cfg)
    rows, errors, plans = results.rows, results.model_errors, results.plan_errors
    summary = summarise(rows)
    episodes = " / ".join(f"{n} x {m}-step episode(s)" for n, m in sorted(episode_settings))
    title = figure_title(rows, f"{len({r.setup.run for r in rows})} run(s), {episodes}")
    figure = plot(summary, Path(cfg.out_dir) / "boots_ablation.png", title)
    log_summary(cfg, summary, errors, figure)
    print(pooling_note(rows) + markdown_table(summary))
    print(errors_table(errors))
    if plans:
        print(plan_table(plans))
    return {
        "rows": [row.to_dict() for row in rows],
        "summary": summary,
        "title": title,
        "seconds": time.perf_counter() - results.started,
    }


def log_summary(cfg: AblationConfig, summary: list[dict], errors: list[dict], figure) -> None:
    """``<out_dir>/tb/summary``: the config, the tables as text and the figure as an image."""
    import matplotlib.pyplot as plt

    logger = TensorboardLogger(exp_name="summary", log_dir=str(Path(cfg.out_dir) / "tb"))
    # the config as text, no hparams: a run without metrics found first would set the
    # HPARAMS dashboard's columns for the whole logdir
    logger.experiment.add_text("config", config_markdown(cfg, "boots_ablation"), 0)
    logger.experiment.add_text("ablation/table", markdown_table(summary), 0)
    logger.experiment.add_text("ablation/model_errors", errors_table(errors), 0)
    logger.experiment.add_figure("figures/boots_ablation", figure, global_step=0)
    plt.close(figure)
    logger.experiment.flush()
