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

import functools
import json
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from tensordict import TensorDictBase  # noqa: E402
from tensordict.nn import TensorDictModuleBase, TensorDictSequential  # noqa: E402
from torchrl.modules import EGreedyModule  # noqa: E402
from torchrl.record.loggers import TensorboardLogger  # noqa: E402
from tqdm import tqdm  # noqa: E402

from boots_trl.agents import (  # noqa: E402
    DQNConfig,
    SLBOConfig,
    ToyMBPOConfig,
    make_dqn,
    make_slbo,
    make_toy_mbpo,
    slbo_iteration,
    toy_epsilon,
    toy_mbpo_iteration,
)
from boots_trl.compat import TOY_KIND, load_data_file, stamp  # noqa: E402
from boots_trl.config import (  # noqa: E402
    config_from_dict,
    config_markdown,
    config_to_dict,
    keep_earlier,
    log_hparams,
)
from boots_trl.envs import PiecewiseLinearMDPEnv, paper_semi_rand_mdp  # noqa: E402
from boots_trl.experiments.markdown import table  # noqa: E402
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
    CollectionStats,
    collect_and_train,
    evaluate_return,
    gradient_step,
    make_replay_buffer,
    quiet_torchrl,
)
from boots_trl.training.run_dir import write_atomic  # noqa: E402

# the tags of the normalized return (return / the exact optimal return, `fig:random-MDP`);
# train/return is the raw undiscounted return of the collected episodes
EVAL_TAG = "eval/normalized_return"
FINAL_TAG = "final/normalized_return"  # the number in table.md
# the columns the HPARAMS page opens with
FIRST_HPARAMS = ("method", "width", "k", "seed", "budget")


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
    """One TensorBoard run per method and seed, ``<root>/<method>__s<seed>``
    (``boots_dqn16_k2__s0``), and ``<root>/summary`` (config, table, figure)."""

    root: Path
    hparams: dict[str, Hparams]  # run_hparams
    metrics: tuple[str, ...]  # the final/* tags every run declares

    @classmethod
    def for_config(cls, cfg: ToyBootsConfig, output_dir: Path, horizon: int) -> ToyLogs:
        metrics = (FINAL_TAG,)
        if cfg.diagnose:
            metrics += (f"{FINAL_TAG}_true_model", f"{FINAL_TAG}_optimal_q")
        root = Path(cfg.log_dir or output_dir) / "tb"
        return cls(root, run_hparams(cfg, horizon), metrics)

    def open(self, name: str, seed: int) -> TensorboardLogger:
        """The run ``<name>__s<seed>`` with its hparams (every run: the same columns)."""
        logger = TensorboardLogger(exp_name=f"{name}__s{seed}", log_dir=str(self.root))
        columns = {"seed": 0, "width": 0, "k": 0}
        for params in self.hparams.values():
            columns.update(params)
        params = {**self.hparams[name], "seed": seed}
        log_hparams(logger, params, self.metrics, columns, first=FIRST_HPARAMS)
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


def zero_q(obs: torch.Tensor, num_actions: int) -> torch.Tensor:
    """``Q = 0`` for every action: model-based planning's leaves (it plans to the end)."""
    return torch.zeros(*obs.shape[:-1], num_actions, dtype=obs.dtype, device=obs.device)


def eval_points(num_batches: int, num_evals: int) -> set[int]:
    """Batch indices (1-based) after which to evaluate; always includes the last."""
    return {int(round(x)) for x in np.linspace(0, num_batches, num_evals + 1)[1:]}


def make_model(mdp, horizon: int | None = None) -> tuple[ToyDynamicsModel, torch.optim.Adam]:
    """A fresh ``f_hat`` (``ToyDynamicsModel``) and its Adam (lr 1e-3, `app:implement_toy`)."""
    model = ToyDynamicsModel(mdp.num_actions, horizon=horizon)
    return model, torch.optim.Adam(model.parameters(), lr=1e-3)


def first_step(cfg: ToyBootsConfig) -> tuple[float, ...]:
    """The extra inputs at which linear pieces are counted: ``t / H = 0`` with a time feature."""
    return (0.0,) if cfg.time_feature else ()


class ToyTrial(ABC):
    """One agent trained on one seed: its env, exploration schedule and evaluation rows.

    A subclass builds its agent after this constructor (which seeds torch and builds the env)
    and sets ``policy``, ``exploration`` and ``epsilon``. :meth:`run` collects
    ``num_trajectories`` episodes with ``policy``, sets the epsilon of ``exploration`` to
    ``epsilon(episodes so far)`` before each batch, hands each batch to ``on_batch`` and
    returns ``result()``.
    """

    policy: TensorDictModuleBase
    exploration: EGreedyModule
    epsilon: Callable[[int], float]
    logger: TensorboardLogger

    def __init__(self, cfg: ToyBootsConfig, mdp, optimum: float, seed: int, num_trajectories):
        torch.manual_seed(seed)
        self.cfg, self.mdp, self.optimum, self.seed = cfg, mdp, optimum, seed
        self.env = PiecewiseLinearMDPEnv(
            mdp, [cfg.num_envs], time_feature=cfg.time_feature, seed=seed
        )
        self.num_trajectories = num_trajectories
        self.num_batches = num_trajectories // cfg.num_envs
        self.points = eval_points(self.num_batches, cfg.num_evals)
        self.history: list[dict] = []

    @abstractmethod
    def on_batch(self, data: TensorDictBase, stats: CollectionStats) -> None:
        """Store a collected ``[N, H]`` batch, update the agent, evaluate at ``points``."""

    def before_batch(self, stats: CollectionStats) -> None:
        self.exploration.eps.fill_(self.epsilon(stats.trajectories))

    def run(self, bar: tqdm) -> dict:
        """Train (advancing ``bar``); what the summary keeps of this run."""
        collect_and_train(
            self.env,
            self.policy,
            self.num_trajectories,
            self.on_batch,
            before_batch=self.before_batch,
            progress=bar.update,
        )
        return self.result()

    @abstractmethod
    def result(self) -> dict:
        """Log the ``final/*`` scalars, close the runs; the history and what else is kept."""

    def evaluate(self, policy, num_states: int | None = None, chunk: int | None = None) -> float:
        """Normalized return of ``policy`` from ``num_states`` (default ``cfg.eval_states``)
        U(0, 1) starts of this seed's stream, `fig:random-MDP`."""
        cfg = self.cfg
        return evaluate_return(
            self.mdp,
            policy,
            self.optimum,
            num_states or cfg.eval_states,
            chunk,
            seed=10_000 + self.seed,
            time_feature=cfg.time_feature,
        ).normalized

    def log_final_return(self, key: str) -> None:
        """``final/normalized_return``: the last evaluation's ``key``, at its step."""
        final = self.history[-1]
        self.logger.log_scalar(FINAL_TAG, final[key], final["trajectories"])


class DQNTrial(ToyTrial):
    """DQN of one width; at ``cfg.boots_width`` also BOOTS-DQN on it (`alg:boots`), through a
    model fit on the run's samples, and (``diagnose``) through the true model and on Q*."""

    def __init__(self, cfg: ToyBootsConfig, mdp, solution, width: int, seed: int, logs: ToyLogs):
        super().__init__(cfg, mdp, solution.optimal_return, seed, cfg.num_trajectories)
        spec, dim = self.env.action_spec_unbatched, self.env.observation_dim
        self.agent = make_dqn(spec, dim, DQNConfig(width=width, gamma=cfg.gamma))
        self.policy, self.exploration = self.agent.policy, self.agent.exploration
        self.epsilon = toy_epsilon
        self.buffer = make_replay_buffer(10_000, 128)
        self.with_boots = width == cfg.boots_width
        # alg:boots: "store all the samples in the set R ... learn f_hat from the data in R"
        self.all_samples = cfg.boots_model_data == "all" and self.with_boots
        self.model_buffer = (
            make_replay_buffer(cfg.num_trajectories * mdp.horizon, 128)
            if self.all_samples
            else self.buffer
        )
        self.model, self.model_optimizer = make_model(mdp, horizon=mdp.horizon)
        self.qstar = optimal_q_module(solution) if self.with_boots and cfg.diagnose else None
        self.logger = logs.open(run_name("dqn", width), seed)
        ks = cfg.boots_k if self.with_boots else ()
        self.boots_loggers = {k: logs.open(run_name("boots", width, k), seed) for k in ks}
        self.losses: list[float] = []

    def on_batch(self, data: TensorDictBase, stats: CollectionStats) -> None:
        self.buffer.extend(data.reshape(-1))
        if self.all_samples:
            self.model_buffer.extend(data.reshape(-1))
        self.losses.append(self.update())
        step = stats.trajectories
        self.logger.log_scalar("loss/qvalue", self.losses[-1], step)
        self.logger.log_scalar("train/return", stats.train_return, step)
        if stats.batches in self.points:
            self.history.append(self.evaluation(step, last=stats.batches == max(self.points)))

    def update(self) -> float:
        """``updates_per_batch`` DQN steps on replay samples; the last one's loss (NaN: none)."""
        loss = float("nan")
        for _ in range(self.cfg.updates_per_batch):
            batch = self.buffer.sample()
            loss = gradient_step(self.agent.loss, self.agent.optimizer, batch)["loss"]
            self.agent.target_updater.step()
        return float(loss)

    def evaluation(self, step: int, last: bool) -> dict:
        """The row of the evaluation at ``step`` trajectories: DQN, BOOTS, the diagnosis."""
        # evaluation (and BOOTS's model fitting) draws on its own RNG stream, so the DQN's
        # training is the same whether or not BOOTS is evaluated on it (tested)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(toy_eval_seed(self.seed, step))
            row = {"trajectories": step, "loss": self.losses[-1]}
            row["dqn"] = self.evaluate(self.agent.actor)
            self.logger.log_scalar(EVAL_TAG, row["dqn"], step)
            if self.with_boots:
                row.update(self.boots_evaluation(step))
                if self.cfg.diagnose and last:
                    row.update(self.diagnosis())
        return row

    def boots_evaluation(self, step: int) -> dict:
        """Fit ``f_hat`` on ``model_buffer`` (warm-started), then BOOTS-k's return per k."""
        cfg = self.cfg
        loss = fit_dynamics(
            self.model, self.model_optimizer, self.model_buffer, cfg.model_steps_per_eval
        )
        returns = self.boots_returns(self.model, self.agent.actor)
        for k, value in returns.items():
            self.boots_loggers[k].log_scalar("loss/model", loss, step)
            self.boots_loggers[k].log_scalar(EVAL_TAG, value, step)
        return {"model_loss": loss, "model_samples": len(self.model_buffer), "boots": returns}

    def diagnosis(self) -> dict:
        """Which part limits BOOTS: the model's error, BOOTS through the true model, then
        BOOTS through the learned model on the exact Q*."""
        truth = true_dynamics(self.mdp, self.cfg.time_feature)
        return {
            "model_error": model_error(self.model, self.mdp),
            "boots_true_model": self.boots_returns(truth, self.agent.actor),
            "boots_optimal_q": self.boots_returns(self.model, self.qstar),
        }

    def boots_returns(self, dynamics, qvalue) -> dict[int, float]:
        """Normalized return of BOOTS-k for every k in ``boots_k`` (`alg:boots`)."""
        returns = {}
        for k in self.cfg.boots_k:
            planner = BootsPlanner.from_env(
                self.env,
                dynamics,
                known_reward(self.mdp),
                qvalue,
                horizon=k,
                gamma=self.cfg.gamma,
                max_episode_steps=self.mdp.horizon,
            )
            returns[k] = self.evaluate(planner, chunk=self.cfg.planning_chunk)
        return returns

    def result(self) -> dict:
        """Log the ``final/*`` scalars and close the runs; the history and piece counts."""
        self.log_final_return("dqn")
        final = self.history[-1]
        diagnoses = (("boots_true_model", "true_model"), ("boots_optimal_q", "optimal_q"))
        for k, logger in self.boots_loggers.items():
            logger.log_scalar(FINAL_TAG, final["boots"][k], final["trajectories"])
            for key, tag in diagnoses if self.cfg.diagnose else ():
                logger.log_scalar(f"{FINAL_TAG}_{tag}", final[key][k], final["trajectories"])
        close(self.logger, *self.boots_loggers.values())
        q, _, policy = greedy_policy_pieces(self.agent.qnet, first_step(self.cfg))
        return {
            "history": self.history,
            "q_pieces": [f.num_pieces for f in q],
            "policy_pieces": policy.num_pieces,
            "finite_losses": bool(np.all(np.isfinite(self.losses))),
        }


class PlanningTrial(ToyTrial):
    """Model-based planning (`app:implement_toy`): learn f_hat on its own data, plan
    exhaustively over the whole remaining horizon with Q = 0."""

    def __init__(self, cfg: ToyBootsConfig, mdp, optimum: float, seed: int, logs: ToyLogs):
        super().__init__(cfg, mdp, optimum, seed, cfg.mb_trajectories)
        self.model, self.model_optimizer = make_model(mdp, horizon=mdp.horizon)
        self.model.eval()
        self.planner = BootsPlanner.from_env(
            self.env,
            self.model,
            known_reward(mdp),
            functools.partial(zero_q, num_actions=mdp.num_actions),
            horizon=mdp.horizon,
            gamma=cfg.gamma,
            max_episode_steps=mdp.horizon,
        )
        eps = toy_epsilon(0)
        self.exploration = EGreedyModule(self.env.action_spec_unbatched, eps, eps)
        self.policy = TensorDictSequential(self.planner, self.exploration)
        self.epsilon = toy_epsilon
        self.buffer = make_replay_buffer(10_000, 128)
        self.logger = logs.open("planning", seed)

    def on_batch(self, data: TensorDictBase, stats: CollectionStats) -> None:
        cfg = self.cfg
        self.buffer.extend(data.reshape(-1))
        loss = fit_dynamics(
            self.model, self.model_optimizer, self.buffer, cfg.mb_model_steps_per_batch
        )
        step = stats.trajectories
        self.logger.log_scalar("loss/model", loss, step)
        if stats.batches in self.points:
            # exhaustive planning is costly: fewer starts along training than at the end
            last = stats.batches == self.num_batches
            states = cfg.eval_states if last else cfg.planning_curve_states
            value = self.evaluate(self.planner, states, cfg.planning_chunk)
            self.logger.log_scalar(EVAL_TAG, value, step)
            self.history.append({"trajectories": step, "planning": value, "model_loss": loss})

    def result(self) -> dict:
        """Log ``final/normalized_return`` and close the run; the history."""
        self.log_final_return("planning")
        close(self.logger)
        return {"history": self.history}


class PolicyOptimisationTrial(ToyTrial):
    """MBPO or SLBO (`sec:random_mdp`): real data -> f_hat -> policy optimisation in f_hat."""

    def __init__(
        self, cfg: ToyBootsConfig, mdp, optimum: float, method: str, seed: int, logs: ToyLogs
    ):
        super().__init__(cfg, mdp, optimum, seed, cfg.baseline_trajectories)
        self.method = method
        spec, dim = self.env.action_spec_unbatched, self.env.observation_dim
        if method == "mbpo":
            self.agent = make_toy_mbpo(spec, dim, ToyMBPOConfig(gamma=cfg.gamma))
            self.iterations, self.iteration = cfg.baseline_iterations_per_batch, toy_mbpo_iteration
        else:
            slbo = SLBOConfig(gamma=cfg.gamma, virtual_episodes=cfg.slbo_virtual_episodes)
            self.agent = make_slbo(spec, dim, slbo)
            # one SLBO outer iteration (5 PPO iterations) per real batch
            self.iterations, self.iteration = 1, slbo_iteration
        self.policy, self.exploration = self.agent.policy, self.agent.exploration
        self.epsilon = self.agent.epsilon
        self.buffer = make_replay_buffer(10_000, 128)
        self.model, self.model_optimizer = make_model(mdp)  # imagine_rollouts adds the time
        self.logger = logs.open(method, seed)
        self.finite = True

    def on_batch(self, data: TensorDictBase, stats: CollectionStats) -> None:
        cfg = self.cfg
        self.buffer.extend(data.reshape(-1))
        model_loss = fit_dynamics(
            self.model, self.model_optimizer, self.buffer, cfg.baseline_model_steps_per_batch
        )
        losses = self.update()
        self.finite = self.finite and bool(np.all(np.isfinite([*losses.values(), model_loss])))
        step = stats.trajectories
        for name, value in losses.items():
            self.logger.log_scalar(f"loss/{name.removeprefix('loss_')}", value, step)
        self.logger.log_scalar("loss/model", model_loss, step)
        self.logger.log_scalar("train/return", stats.train_return, step)
        if stats.batches in self.points:
            value = self.evaluate(self.agent.greedy)
            self.logger.log_scalar(EVAL_TAG, value, step)
            row = {"trajectories": step, self.method: value, "model_loss": model_loss}
            self.history.append({**row, **losses})

    def update(self) -> dict[str, float]:
        """The method's iterations on the model (known r(s, a) = s); the last one's losses."""
        for _ in range(self.iterations):
            losses = self.iteration(
                self.agent,
                self.model,
                self.mdp.reward,
                self.buffer,
                self.mdp.horizon,
                time_feature=self.cfg.time_feature,
            )
        return {name: float(value) for name, value in losses.items()}

    def result(self) -> dict:
        """Log ``final/normalized_return``, close the run; the history, piece counts, loss check."""
        self.log_final_return(self.method)
        close(self.logger)
        extra = first_step(self.cfg)
        _, _, policy = greedy_policy_pieces(self.agent.logits_net, extra)
        result = {
            "history": self.history,
            "policy_pieces": policy.num_pieces,
            "finite_losses": self.finite,
        }
        if self.method == "mbpo":
            result["q_pieces"] = [
                f.num_pieces for f in from_relu_mlp(self.agent.critic_net(), extra)
            ]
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
    figure, (left, right) = plt.subplots(1, 2, figsize=(10, 4.6), dpi=80)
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
        # 1-2-5 ticks with plain labels: a budget inside one decade still gets labels
        axis.xaxis.set_major_locator(matplotlib.ticker.LogLocator(10, subs=(1.0, 2.0, 5.0)))
        axis.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda x, _: f"{x:g}"))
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
    for axis in (left, right):  # below each panel, over no curve
        axis.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3)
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


def _int_keys(runs: list[dict]) -> list[dict]:
    """A DQN run's BOOTS entries read back from JSON, keyed by the int k again."""
    for run in runs:
        for row in run["history"]:
            for key in ("boots", "boots_true_model", "boots_optimal_q"):
                if key in row:
                    row[key] = {int(k): v for k, v in row[key].items()}
    return runs


def replot(summary_path: str | Path, figure_path: str | Path | None = None) -> Path:
    """Redraw ``random_mdp.png`` from a run's ``summary.json`` (no retraining)."""
    summary_path = Path(summary_path)
    summary = load_data_file(summary_path)  # an older summary.json in today's form
    cfg = config_from_dict(ToyBootsConfig, summary["config"])
    results = {
        "dqn": {int(w): _int_keys(runs) for w, runs in summary["runs"]["dqn"].items()},
        "planning": summary["runs"]["planning"],
    }
    results.update({method: summary["runs"][method] for method in cfg.baselines})
    figure_path = Path(figure_path or summary_path.with_name("random_mdp.png"))
    plt.close(plot_panels(results, cfg, figure_path))
    return figure_path


def table_row(method: str, setting: str, values, seeds, **extra) -> dict:
    """One row of the table: the final normalized return per seed, its mean and sample std."""
    values = np.asarray(values, dtype=float)
    return {
        "method": method,
        "setting": setting,
        "final_normalized_return": float(values.mean()),
        "std": float(values.std(ddof=1)) if values.size > 1 else float("nan"),  # sample std
        "std_ddof": 1,
        "values": values.tolist(),  # per seed
        "seeds": list(seeds),
        **extra,
    }


BASELINE_SETTINGS = {
    "mbpo": "SAC, policy/Q 512, M = k = G = 5",
    "slbo": "PPO, policy/V 512, 5 PPO iterations",
}
DIAGNOSES = {
    "boots_true_model": "BOOTS-DQN, true model (diagnosis)",
    "boots_optimal_q": "BOOTS, learned model + exact Q* (diagnosis)",
}


def dqn_rows(results: dict, cfg: ToyBootsConfig) -> list[dict]:
    """DQN per width (with piece counts), BOOTS-DQN per k, the diagnoses per k."""
    rows = []
    for width in cfg.widths:
        runs = results["dqn"][width]
        finals = [r["history"][-1]["dqn"] for r in runs]
        q_pieces, policy_pieces = [r["q_pieces"] for r in runs], [r["policy_pieces"] for r in runs]
        rows.append(
            table_row(
                "DQN",
                f"width {width}",
                finals,
                cfg.seeds,
                q_pieces=q_pieces,
                policy_pieces=policy_pieces,
            )  # fmt: skip
        )
    final = [r["history"][-1] for r in results["dqn"][cfg.boots_width]]
    methods = {"boots": "BOOTS-DQN", **(DIAGNOSES if cfg.diagnose else {})}
    for key, method in methods.items():
        for k in cfg.boots_k:
            setting = f"width {cfg.boots_width}, k = {k}"
            rows.append(table_row(method, setting, [f[key][k] for f in final], cfg.seeds))
    return rows


def baseline_rows(results: dict, cfg: ToyBootsConfig) -> list[dict]:
    """MBPO / SLBO (with piece counts), then model-based planning."""
    rows = []
    for method in cfg.baselines:
        runs = results[method]
        extra = {"policy_pieces": [r["policy_pieces"] for r in runs]}
        if method == "mbpo":
            extra["q_pieces"] = [r["q_pieces"] for r in runs]
        setting = f"{BASELINE_SETTINGS[method]} ({cfg.baseline_trajectories} traj.)"
        finals = [r["history"][-1][method] for r in runs]
        rows.append(table_row(method.upper(), setting, finals, cfg.seeds, **extra))
    setting = f"k = remaining horizon ({cfg.mb_trajectories} traj.)"
    finals = [r["history"][-1]["planning"] for r in results["planning"]]
    rows.append(table_row("model-based planning", setting, finals, cfg.seeds))
    return rows


def build_table(results: dict, cfg: ToyBootsConfig, exact: dict) -> list[dict]:
    """One row per method: final normalized return (mean, std over seeds) and piece counts."""
    optimal = table_row("optimal (exact solve)", "-", [1.0] * len(cfg.seeds), cfg.seeds, **exact)
    return [optimal, *dqn_rows(results, cfg), *baseline_rows(results, cfg)]


def toy_table(rows: list[dict]) -> str:
    """The table as markdown (pieces: per seed, ``Q(.,0)/Q(.,1)`` and the greedy policy)."""
    cells = []
    for r in rows:
        q = r.get("q_pieces")
        q_text = (
            "; ".join("/".join(map(str, p)) for p in q)
            if q and isinstance(q[0], list)
            else ("/".join(map(str, q)) if q else "-")
        )
        p = r.get("policy_pieces")
        p_text = ", ".join(map(str, p)) if isinstance(p, list) else (str(p) if p else "-")
        cells.append([r["method"], r["setting"],
                      f"{r['final_normalized_return']:.4f} +- {r['std']:.4f}", len(r["seeds"]),
                      q_text, p_text])  # fmt: skip
    header = ["method", "width / k", "final return / optimal (mean +- sample std)", "seeds",
              "Q pieces", "policy pieces"]  # fmt: skip
    return table(header, cells)


def train_all(cfg: ToyBootsConfig, mdp, solution, logs: ToyLogs) -> dict:
    """Every agent on every seed: ``{"dqn": {width: runs}, "planning": runs, method: runs}``
    (one result per seed in each list)."""
    optimum = solution.optimal_return
    per_seed = len(cfg.widths) * cfg.num_trajectories + cfg.mb_trajectories
    per_seed += len(cfg.baselines) * cfg.baseline_trajectories
    results: dict = {"dqn": {w: [] for w in cfg.widths}, "planning": []}
    results.update({method: [] for method in cfg.baselines})
    with tqdm(total=len(cfg.seeds) * per_seed, desc="trajectories", mininterval=2.0) as bar:
        for seed in cfg.seeds:
            for width in cfg.widths:
                bar.set_postfix_str(f"seed {seed} DQN-{width}")
                trial = DQNTrial(cfg, mdp, solution, width, seed, logs)
                results["dqn"][width].append(trial.run(bar))
            bar.set_postfix_str(f"seed {seed} planning")
            results["planning"].append(PlanningTrial(cfg, mdp, optimum, seed, logs).run(bar))
            for method in cfg.baselines:
                bar.set_postfix_str(f"seed {seed} {method.upper()}")
                trial = PolicyOptimisationTrial(cfg, mdp, optimum, method, seed, logs)
                results[method].append(trial.run(bar))
    return results


def log_summary(logs: ToyLogs, cfg: ToyBootsConfig, table: str, figure: plt.Figure) -> None:
    """The ``summary`` TensorBoard run: the config and the table as text, the figure."""
    logger = TensorboardLogger(exp_name="summary", log_dir=str(logs.root))
    logger.experiment.add_text("config", config_markdown(cfg, "toy_boots"), 0)
    logger.experiment.add_text("table", table, 0)
    logger.experiment.add_figure("figures/random_mdp", figure, global_step=0)
    close(logger)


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
    exact = {
        "q_pieces": list(solution.stage(0).num_q_pieces),
        "policy_pieces": solution.num_policy_pieces,
    }
    results = train_all(cfg, mdp, solution, logs)
    rows = build_table(results, cfg, exact)
    figure = plot_panels(results, cfg, output_dir / "random_mdp.png")
    table = f"{budget_line(cfg)}\n\n{toy_table(rows)}"
    log_summary(logs, cfg, table, figure)
    plt.close(figure)
    summary = stamp(
        {
            "config": config_to_dict(cfg),
            "optimal_return": solution.optimal_return,
            "exact_pieces": exact,
            "table": rows,
            "runs": {
                "dqn": {str(w): runs for w, runs in results["dqn"].items()},
                "planning": results["planning"],
                **{method: results[method] for method in cfg.baselines},
            },
            "seconds": time.perf_counter() - start,
            "provenance": provenance(time.perf_counter() - start),
        },
        TOY_KIND,
    )
    keep_earlier(output_dir / "summary.json")
    write_atomic(output_dir / "summary.json", json.dumps(summary, indent=1, default=str))
    write_atomic(output_dir / "table.md", table)
    print(table)
    print(f"total {summary['seconds']:.0f} s")
    return summary
