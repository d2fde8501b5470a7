"""The toy experiment of `fig:random-MDP`: DQN, model-based planning and BOOTS-DQN.

Agents (`app:implement_toy`), all on ``paper_semi_rand_mdp()`` (H = 10, r = s):

- DQN of several widths (TorchRL ``DQNLoss`` + ``QValueActor``, SGD 1e-3 / 0.9, replay 1e4,
  target every 50 updates, batch 128, eps = 0.01 + 0.89 exp(-t / 200) per episode);
- BOOTS-DQN (`alg:boots`): the width-``boots_width`` DQN, acting at test time with
  ``BootsPlanner`` (k-step exhaustive lookahead through a dynamics model learned from the
  DQN run's samples (all of them, `alg:boots`), known reward r(s, a) = s, Q bootstrap at
  the leaves; ``diagnose`` also plans with the true dynamics and with the exact Q*_t);
- model-based planning: its own data, the same model class, exhaustive planning over the
  whole remaining horizon with Q = 0 (the paper's exponential-time planner).

Evaluation: return from U(0, 1) starts (``eval_states``) / the exact optimum of ``solve``,
against the number of trajectories. Beyond the paper: exact linear pieces of the trained
Q-networks and of their greedy policies (``from_relu_mlp``) next to those of Q* and pi*.

    python recipes/toy_boots.py                        # default budget, 3 seeds (~10 min)
    python recipes/toy_boots.py budget=paper           # the paper's scale (days on a CPU)
    python recipes/toy_boots.py budget=tiny seeds=0 output_dir=/tmp/toy

- MBPO (discrete SAC, ``DiscreteSACLoss``, on k-step rollouts of a learned model from real
  replay states) and SLBO (PPO, ``ClipPPOLoss`` + GAE, on whole episodes of the learned
  model): the model-based policy-optimisation baselines of the left panel (``baselines``).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from tensordict.nn import TensorDictSequential  # noqa: E402
from torchrl.modules import EGreedyModule  # noqa: E402
from torchrl.record.loggers import TensorboardLogger  # noqa: E402
from tqdm import tqdm  # noqa: E402

from boots_trl.agents import (  # noqa: E402
    DQNConfig,
    MBPOConfig,
    SLBOConfig,
    make_dqn,
    make_mbpo,
    make_slbo,
    mbpo_iteration,
    slbo_iteration,
    toy_epsilon,
)
from boots_trl.config import (  # noqa: E402
    config_from_dict,
    config_markdown,
    config_to_dict,
    log_hparams,
)
from boots_trl.envs import PiecewiseLinearMDPEnv, paper_semi_rand_mdp  # noqa: E402
from boots_trl.experiments.toy_config import (  # noqa: E402, F401 (exported here too)
    BASELINES,
    MODEL_DATA,
    ToyBootsConfig,
    validate,
)
from boots_trl.models import ToyDynamicsModel, fit_dynamics  # noqa: E402
from boots_trl.piecewise import (  # noqa: E402
    from_relu_mlp,
    greedy_policy_pieces,
    optimal_q_module,
    solve,
)
from boots_trl.planners import BootsPlanner  # noqa: E402
from boots_trl.provenance import provenance  # noqa: E402
from boots_trl.seeding import toy_eval_seed  # noqa: E402
from boots_trl.training import (  # noqa: E402
    collect_and_train,
    evaluate_return,
    gradient_step,
    make_replay_buffer,
    quiet_torchrl,
)
from boots_trl.training.run_dir import write_atomic  # noqa: E402


def run_name(method: str, width: int = 0, k: int = 0) -> str:
    """A TensorBoard run's folder: ``dqn64``, ``boots_dqn64_k2``, ``planning``, ``mbpo``."""
    if method == "dqn":
        return f"dqn{width}"
    if method == "boots":
        return f"boots_dqn{width}_k{k}"
    return method


Hparams = dict[str, int | float | str | bool]


def run_hparams(cfg: ToyBootsConfig, horizon: int) -> dict[str, Hparams]:
    """The hparams of every method's TensorBoard run (folder -> hparams; the seed comes apart):
    the method as the table names it and the settings that apply to it."""
    common = {
        "recipe": "toy_boots",
        "budget": cfg.budget,
        "gamma": cfg.gamma,
        "time_feature": cfg.time_feature,
        "num_envs": cfg.num_envs,
        "eval_states": cfg.eval_states,
    }
    dqn = {"trajectories": cfg.num_trajectories, "updates_per_batch": cfg.updates_per_batch}
    runs = {
        run_name("dqn", width): {**common, "method": "DQN", "width": width, **dqn}
        for width in cfg.widths
    }
    for k in cfg.boots_k:
        runs[run_name("boots", cfg.boots_width, k)] = {
            **common,
            "method": "BOOTS-DQN",
            "width": cfg.boots_width,
            "k": k,
            **dqn,
            "model_data": cfg.boots_model_data,
            "model_steps_per_eval": cfg.model_steps_per_eval,
        }
    runs["planning"] = {
        **common,
        "method": "model-based planning",
        "k": horizon,  # the whole remaining horizon
        "trajectories": cfg.mb_trajectories,
        "model_steps_per_batch": cfg.mb_model_steps_per_batch,
    }
    for method in cfg.baselines:
        runs[method] = {
            **common,
            "method": method.upper(),
            "trajectories": cfg.baseline_trajectories,
            "model_steps_per_batch": cfg.baseline_model_steps_per_batch,
            "iterations_per_batch": cfg.baseline_iterations_per_batch if method == "mbpo" else 1,
        }
        if method == "slbo":
            runs[method]["virtual_episodes"] = cfg.slbo_virtual_episodes
    return runs


@dataclass
class ToyLogs:
    """One TensorBoard run per method and seed, ``<root>/<method>/seed<seed>`` (seeds overlay),
    and ``<root>/summary`` (config, table, figure)."""

    root: Path
    hparams: dict[str, Hparams]  # run_hparams
    metrics: tuple[str, ...]  # the final/* tags every run declares

    @classmethod
    def for_config(cls, cfg: ToyBootsConfig, output_dir: Path, horizon: int) -> ToyLogs:
        metrics = ("final/return",)
        if cfg.diagnose:
            metrics += ("final/return_true_model", "final/return_optimal_q")
        root = Path(cfg.log_dir or output_dir) / "tb"
        return cls(root, run_hparams(cfg, horizon), metrics)

    def open(self, name: str, seed: int) -> TensorboardLogger:
        """The run ``name``/``seed<seed>`` with its hparams (every run: the same columns)."""
        logger = TensorboardLogger(exp_name=f"{name}/seed{seed}", log_dir=str(self.root))
        columns = {"seed": 0}
        for params in self.hparams.values():
            columns.update(params)
        log_hparams(logger, {**self.hparams[name], "seed": seed}, self.metrics, columns)
        return logger


def close(*loggers: TensorboardLogger) -> None:
    """Flush and close TensorBoard runs."""
    for logger in loggers:
        logger.experiment.close()


def known_reward(mdp):
    """The known reward r(s, a) of `app:implement_toy` as the planner's ``(s, a, s') -> r``."""
    return lambda obs, action, next_obs: mdp.reward(obs[..., :1], action)


def true_dynamics(mdp, time_feature: bool):
    """The MDP's exact ``f(s, a)`` as a planner model (advancing ``t / H`` with a time feature)."""
    if not time_feature:
        return mdp.dynamics
    step = 1.0 / mdp.horizon
    return lambda obs, action: torch.cat((mdp.dynamics(obs, action), obs[..., 1:] + step), -1)


@torch.no_grad()
def model_error(model, mdp, num_states: int = 4000) -> list[float]:
    """Mean ``|f_hat(s, a) - f(s, a)|`` per action on a uniform grid of ``[0, 1)``."""
    states = (torch.arange(num_states, dtype=torch.float32) + 0.5).unsqueeze(-1) / num_states
    errors = []
    for action in range(mdp.num_actions):
        actions = torch.full((num_states,), action)
        error = model.next_state(states, actions) - mdp.dynamics(states, actions)
        errors.append(float(error.abs().mean()))
    return errors


def eval_points(num_batches: int, num_evals: int) -> set[int]:
    """Batch indices (1-based) after which to evaluate; always includes the last."""
    return {int(round(x)) for x in np.linspace(0, num_batches, num_evals + 1)[1:]}


def evaluate(cfg, mdp, policy, optimum, seed, chunk: int | None = None) -> float:
    """Normalized return of ``policy`` from ``cfg.eval_states`` U(0, 1) starts, `fig:random-MDP`."""
    return evaluate_return(
        mdp,
        policy,
        optimum,
        cfg.eval_states,
        chunk,
        seed=10_000 + seed,
        time_feature=cfg.time_feature,
    ).normalized


def run_dqn(cfg, mdp, solution, width, seed, logs: ToyLogs, bar) -> dict:
    """DQN (and, at ``boots_width``, BOOTS-DQN with a model fit on the run's samples)."""
    optimum = solution.optimal_return
    torch.manual_seed(seed)
    env = PiecewiseLinearMDPEnv(mdp, [cfg.num_envs], time_feature=cfg.time_feature, seed=seed)
    agent = make_dqn(
        env.action_spec_unbatched,
        env.observation_dim,
        DQNConfig(width=width, gamma=cfg.gamma),
    )
    buffer = make_replay_buffer(10_000, 128)
    with_boots = width == cfg.boots_width
    # alg:boots: "store all the samples in the set R ... learn f_hat from the data in R"
    all_samples = cfg.boots_model_data == "all" and with_boots
    model_buffer = (
        make_replay_buffer(cfg.num_trajectories * mdp.horizon, 128) if all_samples else buffer
    )
    model = ToyDynamicsModel(mdp.num_actions, horizon=mdp.horizon)
    model_optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    qstar = optimal_q_module(solution) if with_boots and cfg.diagnose else None
    points = eval_points(cfg.num_trajectories // cfg.num_envs, cfg.num_evals)
    logger = logs.open(run_name("dqn", width), seed)
    boots_loggers = (
        {k: logs.open(run_name("boots", width, k), seed) for k in cfg.boots_k} if with_boots else {}
    )
    history: list[dict] = []
    losses: list[float] = []

    def before_batch(stats):
        agent.exploration.eps.fill_(toy_epsilon(stats.trajectories))

    def boots_returns(dynamics, qvalue) -> dict[int, float]:
        """Normalized return of BOOTS-k for every k in ``boots_k`` (`alg:boots`)."""
        returns = {}
        for k in cfg.boots_k:
            planner = BootsPlanner.from_env(
                env,
                dynamics,
                known_reward(mdp),
                qvalue,
                horizon=k,
                gamma=cfg.gamma,
                max_episode_steps=mdp.horizon,
            )
            returns[k] = evaluate(cfg, mdp, planner, optimum, seed, cfg.planning_chunk)
        return returns

    def on_batch(data, stats):
        buffer.extend(data.reshape(-1))
        if all_samples:
            model_buffer.extend(data.reshape(-1))
        for _ in range(cfg.updates_per_batch):
            loss = gradient_step(agent.loss, agent.optimizer, buffer.sample())["loss"]
            agent.target_updater.step()
        losses.append(float(loss))
        step = stats.trajectories
        logger.log_scalar("loss/qvalue", losses[-1], step)
        logger.log_scalar("train/return", stats.train_return, step)
        if stats.batches not in points:
            return
        # evaluation (and BOOTS's model fitting) draws on its own RNG stream, so the DQN's
        # training is the same whether or not BOOTS is evaluated on it (tested)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(toy_eval_seed(seed, step))
            row = {"trajectories": step, "loss": losses[-1]}
            row["dqn"] = evaluate(cfg, mdp, agent.actor, optimum, seed)
            logger.log_scalar("eval/return", row["dqn"], step)
            if with_boots:
                row["model_loss"] = fit_dynamics(
                    model, model_optimizer, model_buffer, cfg.model_steps_per_eval
                )
                row["model_samples"] = len(model_buffer)
                row["boots"] = boots_returns(model, agent.actor)
                for k, value in row["boots"].items():
                    boots_loggers[k].log_scalar("loss/model", row["model_loss"], step)
                    boots_loggers[k].log_scalar("eval/return", value, step)
                if cfg.diagnose and stats.batches == max(points):
                    # which part limits BOOTS: swap in the true model, then the exact Q*
                    row["model_error"] = model_error(model, mdp)
                    row["boots_true_model"] = boots_returns(
                        true_dynamics(mdp, cfg.time_feature), agent.actor
                    )
                    row["boots_optimal_q"] = boots_returns(model, qstar)
        history.append(row)

    collect_and_train(
        env,
        agent.policy,
        cfg.num_trajectories,
        on_batch,
        before_batch=before_batch,
        progress=bar.update,
    )
    final = history[-1]
    logger.log_scalar("final/return", final["dqn"], final["trajectories"])
    for k, boots_logger in boots_loggers.items():
        boots_logger.log_scalar("final/return", final["boots"][k], final["trajectories"])
        if cfg.diagnose:
            for key, tag in (("boots_true_model", "true_model"), ("boots_optimal_q", "optimal_q")):
                boots_logger.log_scalar(f"final/return_{tag}", final[key][k], final["trajectories"])
    close(logger, *boots_loggers.values())
    extra = (0.0,) if cfg.time_feature else ()  # pieces at the first step
    q, _, policy = greedy_policy_pieces(agent.qnet, extra)
    return {
        "history": history,
        "q_pieces": [f.num_pieces for f in q],
        "policy_pieces": policy.num_pieces,
        "finite_losses": bool(np.all(np.isfinite(losses))),
    }


def run_model_based_planning(cfg, mdp, optimum, seed, logs: ToyLogs, bar) -> dict:
    """Model-based planning (`app:implement_toy`): learn f_hat, plan exhaustively to the end."""
    torch.manual_seed(seed)
    env = PiecewiseLinearMDPEnv(mdp, [cfg.num_envs], time_feature=cfg.time_feature, seed=seed)
    model = ToyDynamicsModel(mdp.num_actions, horizon=mdp.horizon)
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    model.eval()

    def zero_q(obs):
        return torch.zeros(*obs.shape[:-1], mdp.num_actions, dtype=obs.dtype, device=obs.device)

    planner = BootsPlanner.from_env(
        env,
        model,
        known_reward(mdp),
        zero_q,
        horizon=mdp.horizon,
        gamma=cfg.gamma,
        max_episode_steps=mdp.horizon,
    )
    exploration = EGreedyModule(env.action_spec_unbatched, toy_epsilon(0), toy_epsilon(0))
    policy = TensorDictSequential(planner, exploration)
    buffer = make_replay_buffer(10_000, 128)
    num_batches = cfg.mb_trajectories // cfg.num_envs
    points = eval_points(num_batches, cfg.num_evals)
    logger = logs.open("planning", seed)
    history: list[dict] = []

    def before_batch(stats):
        exploration.eps.fill_(toy_epsilon(stats.trajectories))

    def on_batch(data, stats):
        buffer.extend(data.reshape(-1))
        loss = fit_dynamics(model, optimizer, buffer, cfg.mb_model_steps_per_batch)
        step = stats.trajectories
        logger.log_scalar("loss/model", loss, step)
        if stats.batches in points:
            final = stats.batches == num_batches
            states = cfg.eval_states if final else cfg.planning_curve_states
            value = evaluate_return(
                mdp,
                planner,
                optimum,
                states,
                cfg.planning_chunk,
                seed=10_000 + seed,
                time_feature=cfg.time_feature,
            ).normalized
            logger.log_scalar("eval/return", value, step)
            history.append({"trajectories": step, "planning": value, "model_loss": loss})

    collect_and_train(
        env,
        policy,
        cfg.mb_trajectories,
        on_batch,
        before_batch=before_batch,
        progress=bar.update,
    )
    logger.log_scalar("final/return", history[-1]["planning"], history[-1]["trajectories"])
    close(logger)
    return {"history": history}


def run_policy_optimisation(cfg, mdp, optimum, method, seed, logs: ToyLogs, bar) -> dict:
    """MBPO or SLBO (`sec:random_mdp`): real data -> f_hat -> policy optimisation in f_hat."""
    torch.manual_seed(seed)
    env = PiecewiseLinearMDPEnv(mdp, [cfg.num_envs], time_feature=cfg.time_feature, seed=seed)
    spec, dim = env.action_spec_unbatched, env.observation_dim
    if method == "mbpo":
        agent = make_mbpo(spec, dim, MBPOConfig(gamma=cfg.gamma))
        iterations = cfg.baseline_iterations_per_batch
        update = mbpo_iteration
    else:
        agent = make_slbo(
            spec, dim, SLBOConfig(gamma=cfg.gamma, virtual_episodes=cfg.slbo_virtual_episodes)
        )
        iterations = 1  # one SLBO outer iteration (5 PPO iterations) per real batch
        update = slbo_iteration
    buffer = make_replay_buffer(10_000, 128)
    model = ToyDynamicsModel(mdp.num_actions)
    model_optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    points = eval_points(cfg.baseline_trajectories // cfg.num_envs, cfg.num_evals)
    logger = logs.open(method, seed)
    history: list[dict] = []
    finite = True

    def before_batch(stats):
        agent.exploration.eps.fill_(agent.epsilon(stats.trajectories))

    def on_batch(data, stats):
        nonlocal finite
        buffer.extend(data.reshape(-1))
        model_loss = fit_dynamics(
            model, model_optimizer, buffer, cfg.baseline_model_steps_per_batch
        )
        for _ in range(iterations):
            losses = update(
                agent,
                model,
                mdp.reward,  # known r(s, a) = s
                buffer,
                mdp.horizon,
                time_feature=cfg.time_feature,
            )
        step = stats.trajectories
        values = {name: float(value) for name, value in losses.items()}
        finite = finite and bool(np.all(np.isfinite(list(values.values()) + [model_loss])))
        for name, value in values.items():
            logger.log_scalar(f"loss/{name.removeprefix('loss_')}", value, step)
        logger.log_scalar("loss/model", model_loss, step)
        logger.log_scalar("train/return", stats.train_return, step)
        if stats.batches in points:
            value = evaluate(cfg, mdp, agent.greedy, optimum, seed)
            logger.log_scalar("eval/return", value, step)
            history.append(
                {"trajectories": step, method: value, "model_loss": model_loss, **values}
            )

    collect_and_train(
        env,
        agent.policy,
        cfg.baseline_trajectories,
        on_batch,
        before_batch=before_batch,
        progress=bar.update,
    )
    logger.log_scalar("final/return", history[-1][method], history[-1]["trajectories"])
    close(logger)
    extra = (0.0,) if cfg.time_feature else ()
    _, _, policy = greedy_policy_pieces(agent.logits_net, extra)
    result = {"history": history, "policy_pieces": policy.num_pieces, "finite_losses": finite}
    if method == "mbpo":
        result["q_pieces"] = [f.num_pieces for f in from_relu_mlp(agent.critic_net(), extra)]
    return result


def _curves(runs: list[dict], key, sub=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Trajectories, mean and sample std (ddof 1; 0 for one seed) over seeds of one curve."""
    xs = np.array([row["trajectories"] for row in runs[0]["history"]])
    ys = np.array(
        [[row[key] if sub is None else row[key][sub] for row in r["history"]] for r in runs]
    )
    return xs, ys.mean(0), ys.std(0, ddof=1) if len(runs) > 1 else np.zeros(xs.shape)


def plot_panels(results: dict, cfg: ToyBootsConfig, path: Path) -> plt.Figure:
    """`fig:random-MDP`: left DQN widths + model-based planning, right BOOTS-DQN per k."""
    figure, (left, right) = plt.subplots(1, 2, figsize=(10, 3.8), dpi=80)
    for width in cfg.widths:
        xs, mean, std = _curves(results["dqn"][width], "dqn")
        left.plot(xs, mean, label=f"DQN-{width}")
        left.fill_between(xs, mean - std, mean + std, alpha=0.2)
    for method in cfg.baselines:
        xs, mean, std = _curves(results[method], method)
        left.plot(xs, mean, "-.", label=method.upper())
        left.fill_between(xs, mean - std, mean + std, alpha=0.2)
    xs, mean, std = _curves(results["planning"], "planning")
    for axis in (left, right):
        axis.plot(xs, mean, "k--", label="model-based planning")
        axis.axhline(1.0, color="tab:red", lw=1, label="optimal (exact)")
        axis.set_xlabel("trajectories")
        axis.set_xscale("log")
        axis.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        axis.set_ylabel("return / optimal return")
    boots_runs = results["dqn"][cfg.boots_width]
    xs, mean, _ = _curves(boots_runs, "dqn")
    right.plot(xs, mean, label=f"DQN-{cfg.boots_width} (k = 0)")
    for k in cfg.boots_k:
        xs, mean, std = _curves(boots_runs, "boots", k)
        right.plot(xs, mean, label=f"BOOTS-DQN k = {k}")
        right.fill_between(xs, mean - std, mean + std, alpha=0.2)
    left.set_title("DQN, MBPO, SLBO and model-based planning")
    right.set_title(f"BOOTS-DQN (DQN-{cfg.boots_width}, learned model)")
    for axis in (left, right):
        axis.legend(fontsize=7)
    figure.suptitle(budget_line(cfg), fontsize=9)
    figure.tight_layout()
    figure.savefig(path)
    return figure


def budget_line(cfg: ToyBootsConfig) -> str:
    """The budget a figure or table shows, in one line."""
    return (
        f"budget={cfg.budget}: {cfg.num_trajectories} trajectories per DQN, "
        f"{cfg.updates_per_batch} updates per {cfg.num_envs} episodes, "
        f"{len(cfg.seeds)} seed(s) (mean +- sample std)"
    )


def replot(summary_path: str | Path, figure_path: str | Path | None = None) -> Path:
    """Redraw ``random_mdp.png`` from a run's ``summary.json`` (no retraining)."""
    summary_path = Path(summary_path)
    summary = json.loads(summary_path.read_text())
    cfg = config_from_dict(ToyBootsConfig, summary["config"])

    def int_keys(runs: list[dict]) -> list[dict]:
        for run in runs:
            for row in run["history"]:
                for key in ("boots", "boots_true_model", "boots_optimal_q"):
                    if key in row:
                        row[key] = {int(k): v for k, v in row[key].items()}
        return runs

    results = {
        "dqn": {int(w): int_keys(runs) for w, runs in summary["runs"]["dqn"].items()},
        "planning": summary["runs"]["planning"],
    }
    results.update({method: summary["runs"][method] for method in cfg.baselines})
    figure_path = Path(figure_path or summary_path.with_name("random_mdp.png"))
    plt.close(plot_panels(results, cfg, figure_path))
    return figure_path


def build_table(results: dict, cfg: ToyBootsConfig, exact: dict) -> list[dict]:
    """One row per method: final normalized return (mean, std over seeds) and piece counts."""

    def row(method, setting, values, **extra):
        values = np.asarray(values, dtype=float)
        return {
            "method": method,
            "setting": setting,
            "final_normalized_return": float(values.mean()),
            "std": float(values.std(ddof=1)) if values.size > 1 else float("nan"),  # sample std
            "std_ddof": 1,
            "values": values.tolist(),  # per seed
            "seeds": list(cfg.seeds),
            **extra,
        }

    rows = [row("optimal (exact solve)", "-", [1.0] * len(cfg.seeds), **exact)]
    for width in cfg.widths:
        runs = results["dqn"][width]
        rows.append(
            row(
                "DQN",
                f"width {width}",
                [r["history"][-1]["dqn"] for r in runs],
                q_pieces=[r["q_pieces"] for r in runs],
                policy_pieces=[r["policy_pieces"] for r in runs],
            )
        )
    for k in cfg.boots_k:
        runs = results["dqn"][cfg.boots_width]
        rows.append(
            row(
                "BOOTS-DQN",
                f"width {cfg.boots_width}, k = {k}",
                [r["history"][-1]["boots"][k] for r in runs],
            )
        )
    if cfg.diagnose:
        final = [r["history"][-1] for r in results["dqn"][cfg.boots_width]]
        for key, method in (
            ("boots_true_model", "BOOTS-DQN, true model (diagnosis)"),
            ("boots_optimal_q", "BOOTS, learned model + exact Q* (diagnosis)"),
        ):
            for k in cfg.boots_k:
                rows.append(
                    row(method, f"width {cfg.boots_width}, k = {k}", [f[key][k] for f in final])
                )
    settings = {
        "mbpo": "SAC, policy/Q 512, M = k = G = 5",
        "slbo": "PPO, policy/V 512, 5 PPO iterations",
    }
    for method in cfg.baselines:
        runs = results[method]
        extra = {"policy_pieces": [r["policy_pieces"] for r in runs]}
        if method == "mbpo":
            extra["q_pieces"] = [r["q_pieces"] for r in runs]
        rows.append(
            row(
                method.upper(),
                f"{settings[method]} ({cfg.baseline_trajectories} traj.)",
                [r["history"][-1][method] for r in runs],
                **extra,
            )
        )
    rows.append(
        row(
            "model-based planning",
            f"k = remaining horizon ({cfg.mb_trajectories} traj.)",
            [r["history"][-1]["planning"] for r in results["planning"]],
        )
    )
    return rows


def table_markdown(rows: list[dict]) -> str:
    """The table as markdown (pieces: per seed, ``Q(.,0)/Q(.,1)`` and the greedy policy)."""
    lines = [
        "| method | width / k | final return / optimal (mean +- sample std) | seeds | Q pieces | "
        "policy pieces |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        q = r.get("q_pieces")
        q_text = (
            "; ".join("/".join(map(str, p)) for p in q)
            if q and isinstance(q[0], list)
            else ("/".join(map(str, q)) if q else "-")
        )
        p = r.get("policy_pieces")
        p_text = ", ".join(map(str, p)) if isinstance(p, list) else (str(p) if p else "-")
        lines.append(
            f"| {r['method']} | {r['setting']} | {r['final_normalized_return']:.4f} +- "
            f"{r['std']:.4f} | {len(r['seeds'])} | {q_text} | {p_text} |"
        )
    return "\n".join(lines) + "\n"


def run(cfg: ToyBootsConfig) -> dict:
    """Run every agent for every seed; write PNG, JSON and markdown; return the summary."""
    cfg = validate(cfg)
    torch.set_num_threads(cfg.threads)
    quiet_torchrl()
    start = time.perf_counter()
    output_dir = Path(cfg.output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    mdp = paper_semi_rand_mdp(gamma=cfg.gamma)
    logs = ToyLogs.for_config(cfg, output_dir, mdp.horizon)
    solution = solve(mdp)
    optimum = solution.optimal_return
    exact = {
        "q_pieces": list(solution.stage(0).num_q_pieces),
        "policy_pieces": solution.num_policy_pieces,
    }
    per_seed = len(cfg.widths) * cfg.num_trajectories + cfg.mb_trajectories
    per_seed += len(cfg.baselines) * cfg.baseline_trajectories
    total = len(cfg.seeds) * per_seed
    results: dict = {"dqn": {w: [] for w in cfg.widths}, "planning": []}
    results.update({method: [] for method in cfg.baselines})
    with tqdm(total=total, desc="trajectories", mininterval=2.0) as bar:
        for seed in cfg.seeds:
            for width in cfg.widths:
                bar.set_postfix_str(f"seed {seed} DQN-{width}")
                results["dqn"][width].append(run_dqn(cfg, mdp, solution, width, seed, logs, bar))
            bar.set_postfix_str(f"seed {seed} planning")
            results["planning"].append(run_model_based_planning(cfg, mdp, optimum, seed, logs, bar))
            for method in cfg.baselines:
                bar.set_postfix_str(f"seed {seed} {method.upper()}")
                results[method].append(
                    run_policy_optimisation(cfg, mdp, optimum, method, seed, logs, bar)
                )
    rows = build_table(results, cfg, exact)
    figure = plot_panels(results, cfg, output_dir / "random_mdp.png")
    table = f"{budget_line(cfg)}\n\n{table_markdown(rows)}"
    summary_logger = TensorboardLogger(exp_name="summary", log_dir=str(logs.root))
    summary_logger.experiment.add_text("config", config_markdown(cfg, "toy_boots"), 0)
    summary_logger.experiment.add_text("table", table, 0)
    summary_logger.experiment.add_figure("figures/random_mdp", figure, global_step=0)
    plt.close(figure)
    close(summary_logger)
    summary = {
        "config": config_to_dict(cfg),
        "optimal_return": optimum,
        "exact_pieces": exact,
        "table": rows,
        "runs": {
            "dqn": {str(w): runs for w, runs in results["dqn"].items()},
            "planning": results["planning"],
            **{method: results[method] for method in cfg.baselines},
        },
        "seconds": time.perf_counter() - start,
        "provenance": provenance(time.perf_counter() - start),
    }
    write_atomic(output_dir / "summary.json", json.dumps(summary, indent=1, default=str))
    write_atomic(output_dir / "table.md", table)
    print(table)
    print(f"total {summary['seconds']:.0f} s")
    return summary
