"""Tests of `boots_trl.planners`: exact answers first (brute force, exact Q*, LQR)."""

from __future__ import annotations

import dataclasses
import itertools
import warnings

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.data import Bounded, Categorical, Composite, OneHot, Unbounded
from torchrl.envs import EnvBase, InitTracker, StepCounter, TransformedEnv
from torchrl.envs.utils import check_env_specs
from torchrl.modules import MLP, ProbabilisticActor, QValueActor, TanhNormal, ValueOperator

from boots_trl import keys
from boots_trl.envs import (
    LearnedModelEnv,
    PiecewiseLinearMDPEnv,
    expressivity_mdp,
    paper_semi_rand_mdp,
)
from boots_trl.models import DeltaMLPDynamics
from boots_trl.piecewise import optimal_q_module, solve
from boots_trl.planners import (
    BootsPlanner,
    CEMConfig,
    PlannerConfig,
    functional,
    reparametrise,
)

# ------------------------------------------------------------------------------ helpers


def mdp_reward(mdp):
    """The paper's r(s, a) as the planner's (obs, action, next_obs) callable."""
    return lambda obs, action, next_obs: mdp.reward(obs, action)


def rollout_returns(mdp, planner, states: torch.Tensor, steps: int, gamma: float) -> torch.Tensor:
    """Discounted return of ``planner`` from ``states [M, 1]`` on the true MDP (plain loop)."""
    obs, total = states.clone(), torch.zeros_like(states)
    for t in range(steps):
        step_count = torch.full((obs.shape[0], 1), t, dtype=torch.long)
        td = TensorDict({keys.OBSERVATION: obs, keys.STEP_COUNT: step_count}, [obs.shape[0]])
        action = planner(td)[keys.ACTION]
        total = total + gamma**t * mdp.reward(obs, action)
        obs = mdp.dynamics(obs, action)
    return total.squeeze(-1)


def time_indexed_q(mdp) -> TensorDictModule:
    """Exact finite-horizon Q*: ``Q*_c(s, .)`` for an imagined state at step count ``c``."""
    return optimal_q_module(solve(mdp))


def bit(state: torch.Tensor, h: int) -> torch.Tensor:
    """``bit_h(s) = floor(2^h s) mod 2`` (`thm:optimal_pi`)."""
    return torch.floor(state * 2.0**h).remainder(2).long()


def indicator_q(H: int, k: int, gamma: float):
    """The Q of the proof of `thm:planning`: ``1[s in G] * 2 / (1 - gamma)``."""

    def q(obs: torch.Tensor) -> torch.Tensor:
        in_g = torch.ones(obs.shape[:-1], dtype=torch.bool)
        for h in range(H - k + 1, H + 1):
            in_g = in_g & (bit(obs[..., 0], h) == 1)
        value = in_g.to(obs.dtype) * 2.0 / (1.0 - gamma)
        return value.unsqueeze(-1).expand(*obs.shape[:-1], 2)

    return q


class RandomProblem:
    """A small random problem: ``s' = tanh(W_a s + b_a)``, reward and done of (s, a, s')."""

    def __init__(self, num_actions: int, obs_dim: int = 2, seed: int = 0) -> None:
        g = torch.Generator().manual_seed(seed)
        self.w = torch.randn(num_actions, obs_dim, obs_dim, generator=g, dtype=torch.float64)
        self.b = torch.randn(num_actions, obs_dim, generator=g, dtype=torch.float64)
        self.c = torch.randn(obs_dim, generator=g, dtype=torch.float64)
        self.v = torch.randn(obs_dim, num_actions, generator=g, dtype=torch.float64)
        self.cost = torch.randn(num_actions, generator=g, dtype=torch.float64)

    def dynamics(self, obs, action):
        w, b = self.w[action], self.b[action]
        return torch.tanh((w @ obs.unsqueeze(-1)).squeeze(-1) + b)

    def reward(self, obs, action, next_obs):
        return (next_obs @ self.c + obs[..., 0] + self.cost[action]).unsqueeze(-1)

    def done(self, obs, action, next_obs):
        return next_obs[..., :1] > 0.6

    def q(self, obs):
        return torch.sin(3 * obs @ self.v)


def brute_force(problem, obs, num_actions, k, gamma, objective="paper", with_done=True):
    """``[M, A]`` value of each first action by enumerating every sequence (plain loops)."""
    if k == 0:  # greedy: Q(s, a) itself
        return torch.stack([problem.q(obs[m]) for m in range(obs.shape[0])])
    values = torch.full((obs.shape[0], num_actions), -float("inf"), dtype=torch.float64)
    for m in range(obs.shape[0]):
        for seq in itertools.product(range(num_actions), repeat=k):
            s, total, alive = obs[m], 0.0, 1.0
            for h in range(k):
                a = torch.tensor(seq[h])
                s_next = problem.dynamics(s, a)
                weight = gamma**h if objective == "paper" else float(h < k - 1)
                total += weight * alive * float(problem.reward(s, a, s_next))
                if with_done and bool(problem.done(s, a, s_next)):
                    alive = 0.0
                s = s_next
            q = problem.q(s)
            if objective == "paper":
                total += gamma**k * alive * float(q.max())
            else:
                total += alive * float(q[seq[k - 1]])
            values[m, seq[0]] = max(values[m, seq[0]], total)
    return values


# ------------------------------------------------------------------------------ functional


def test_objective_weights():
    assert functional.objective_weights(3, 0.5) == ([1.0, 0.5, 0.25], 0.125)
    assert functional.objective_weights(3, 0.5, "authors") == ([1.0, 1.0, 0.0], 1.0)
    assert functional.objective_weights(0, 0.9) == ([], 1.0)
    with pytest.raises(ValueError, match="k must be >= 0"):
        functional.objective_weights(-1, 0.9)
    with pytest.raises(ValueError, match="needs horizon k >= 1"):
        functional.objective_weights(0, 0.9, "authors")
    with pytest.raises(ValueError, match="objective must be one of"):
        functional.objective_weights(1, 0.9, "bogus")


def test_action_sequences_and_cem_update():
    seqs = functional.action_sequences(3, 2)
    assert seqs.tolist() == [[i, j] for i in range(3) for j in range(3)]
    samples = torch.arange(12.0).reshape(1, 4, 3, 1)  # [M, N, K, d]
    scores = torch.tensor([[0.0, 3.0, 2.0, 1.0]])
    mean, std = functional.cem_update(
        torch.zeros(1, 3, 1), torch.ones(1, 3, 1), samples, scores, 2, 0.5
    )
    elites = samples[0, [1, 2]]
    torch.testing.assert_close(mean[0], 0.5 * elites.mean(0))
    torch.testing.assert_close(std[0], 0.5 + 0.5 * elites.std(0, correction=0))
    shifted, _ = functional.shift_warm_start(mean, std, torch.zeros(1), torch.ones(1))
    torch.testing.assert_close(shifted[0, :2], mean[0, 1:])
    assert shifted[0, 2].item() == 0.0


@pytest.mark.parametrize(
    ("num_actions", "k", "objective"),
    [(2, 0, "paper"), (2, 1, "paper"), (3, 2, "paper"), (2, 4, "paper"), (3, 3, "authors")],
)
def test_exhaustive_matches_brute_force(num_actions, k, objective):
    problem = RandomProblem(num_actions, seed=k + 10 * num_actions)
    obs = torch.rand(4, 2, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    gamma = 0.8
    planner = BootsPlanner(
        problem.dynamics,
        problem.reward,
        problem.q,
        done=problem.done,
        action_spec=Categorical(num_actions),
        horizon=k,
        gamma=gamma,
        objective=objective,
    )
    expected = brute_force(problem, obs, num_actions, k, gamma, objective)
    weights = functional.objective_weights(k, gamma, objective)
    terminal = "previous" if objective == "authors" else "max"
    got = functional.exhaustive_search(
        obs, planner._step, lambda s, h: planner._q(s, None, h), num_actions, k, *weights, terminal
    )
    torch.testing.assert_close(got, expected, rtol=1e-10, atol=1e-10)
    out = planner(TensorDict({keys.OBSERVATION: obs}, [4]))
    torch.testing.assert_close(out[keys.ACTION], expected.argmax(-1))
    torch.testing.assert_close(out[planner.planner_key, "value"][:, 0], expected.amax(-1))


def test_beam_search_exact_when_wide_and_bounded_when_narrow():
    problem = RandomProblem(3, seed=3)
    obs = torch.rand(6, 2, generator=torch.Generator().manual_seed(2), dtype=torch.float64)
    exact = brute_force(problem, obs, 3, 4, 0.9)
    common = dict(done=problem.done, action_spec=Categorical(3), horizon=4, gamma=0.9)
    wide = BootsPlanner(
        problem.dynamics, problem.reward, problem.q, method="beam", beam_width=27, **common
    )
    out = wide(TensorDict({keys.OBSERVATION: obs}, [6]))
    torch.testing.assert_close(out["boots", "value"][:, 0], exact.amax(-1))
    narrow = BootsPlanner(
        problem.dynamics, problem.reward, problem.q, method="beam", beam_width=2, **common
    )
    value = narrow(TensorDict({keys.OBSERVATION: obs}, [6]))["boots", "value"][:, 0]
    assert (value <= exact.amax(-1) + 1e-12).all()


def test_exhaustive_memory_guard_and_batch_shapes():
    problem = RandomProblem(2)
    planner = BootsPlanner(
        problem.dynamics,
        problem.reward,
        problem.q,
        action_spec=Categorical(2),
        horizon=10,
        max_memory_bytes=10**5,
    )
    obs = torch.rand(8, 2, dtype=torch.float64)
    with pytest.raises(ValueError, match="beam_width"):
        planner(TensorDict({keys.OBSERVATION: obs}, [8]))
    planner.max_memory_bytes = 2**31
    flat = planner(TensorDict({keys.OBSERVATION: obs}, [8]))[keys.ACTION]
    nested = planner(TensorDict({keys.OBSERVATION: obs.reshape(2, 4, 2)}, [2, 4]))[keys.ACTION]
    assert nested.shape == (2, 4)
    torch.testing.assert_close(nested.reshape(-1), flat)
    planner.horizon = 2
    planner.reward_weights, planner.terminal_weight = functional.objective_weights(2, 0.99)
    index = planner(TensorDict({keys.OBSERVATION: obs}, [8]))[keys.ACTION]
    one_hot = BootsPlanner(  # one-hot specs: the model callables receive one-hot actions
        lambda s, a: problem.dynamics(s, a.argmax(-1)),
        lambda s, a, n: problem.reward(s, a.argmax(-1), n),
        problem.q,
        horizon=2,
        action_spec=OneHot(2, dtype=torch.float64),
    )
    action = one_hot(TensorDict({keys.OBSERVATION: obs}, [8]))[keys.ACTION]
    torch.testing.assert_close(action, nn.functional.one_hot(index, 2).double())


# ------------------------------------------------------------------------------ toy MDPs


@pytest.fixture(scope="module")
def semi_rand():
    mdp = paper_semi_rand_mdp()
    states = mdp.sample_initial_states((256,), torch.Generator().manual_seed(0))
    return mdp, solve(mdp), states


def test_zero_q_full_horizon_is_optimal(semi_rand):
    mdp, solution, states = semi_rand
    zero_q = lambda obs: obs.new_zeros(*obs.shape[:-1], mdp.num_actions)  # noqa: E731
    planner = BootsPlanner(
        mdp.dynamics,
        mdp_reward(mdp),
        zero_q,
        action_spec=Categorical(2),
        horizon=mdp.horizon,
        gamma=mdp.gamma,
        max_episode_steps=mdp.horizon,
    )
    returns = rollout_returns(mdp, planner, states, mdp.horizon, mdp.gamma)
    torch.testing.assert_close(returns, solution.v(states[:, 0]), rtol=1e-9, atol=1e-9)
    stderr = 3 * returns.std().item() / returns.numel() ** 0.5
    assert abs(returns.mean().item() - solution.optimal_return) < stderr


@pytest.mark.parametrize("k", [0, 1, 3])
def test_exact_q_star_any_k_is_optimal(semi_rand, k):
    mdp, solution, states = semi_rand
    planner = BootsPlanner(
        mdp.dynamics,
        mdp_reward(mdp),
        time_indexed_q(mdp),
        action_spec=Categorical(2),
        horizon=k,
        gamma=mdp.gamma,
        max_episode_steps=mdp.horizon,
    )
    returns = rollout_returns(mdp, planner, states, mdp.horizon, mdp.gamma)
    torch.testing.assert_close(returns, solution.v(states[:, 0]), rtol=1e-9, atol=1e-9)


def test_env_rollout_and_collector(semi_rand):
    """``env.rollout(n, policy=planner)``: exact Q* (read from step_count) + k=2 is optimal."""
    mdp, solution, _ = semi_rand
    env = PiecewiseLinearMDPEnv(mdp, batch_size=[64], dtype=torch.float64, seed=0)
    planner = BootsPlanner.from_env(
        env,
        mdp.dynamics,
        mdp_reward(mdp),
        time_indexed_q(mdp),
        horizon=2,
        gamma=mdp.gamma,
        max_episode_steps=mdp.horizon,
        compile=False,
    )
    rollout = env.rollout(mdp.horizon, policy=planner)
    assert rollout.batch_size == (64, mdp.horizon)
    assert rollout[planner.planner_key, "value"].shape == (64, mdp.horizon, 1)
    returns = rollout["next", keys.REWARD].sum((1, 2))
    states = rollout[keys.OBSERVATION][:, 0, 0]
    torch.testing.assert_close(returns, solution.v(states), rtol=1e-9, atol=1e-9)
    # the planner's value at t = 0 is the exact V*(s_0) (true model, exact Q*)
    torch.testing.assert_close(rollout[planner.planner_key, "value"][:, 0, 0], solution.v(states))

    from torchrl.collectors import Collector

    collector = Collector(
        env, planner, frames_per_batch=128, total_frames=128, auto_register_policy_transforms=False
    )
    batch = next(iter(collector))
    collector.shutdown()
    assert batch.numel() == 128 and (batch[keys.ACTION] >= 0).all()


def test_k0_is_greedy_with_q_value_actor():
    net = MLP(in_features=1, out_features=2, num_cells=[16], activation_class=nn.ReLU)
    actor = QValueActor(net, in_keys=[keys.OBSERVATION], spec=Categorical(2))
    mdp = paper_semi_rand_mdp()
    planner = BootsPlanner(
        mdp.dynamics, mdp_reward(mdp), actor, action_spec=Categorical(2), horizon=0
    )
    td = TensorDict({keys.OBSERVATION: torch.rand(64, 1)}, [64])
    expected = actor(td.clone())[keys.ACTION]
    torch.testing.assert_close(planner(td)[keys.ACTION], expected)


@pytest.mark.parametrize("H", [5, 7])
def test_thm_planning_indicator_q(H):
    """`thm:planning`: with the proof's indicator Q, k-step planning acts as pi*; k=0 does not."""
    mdp = expressivity_mdp(H)
    states = mdp.sample_initial_states((2048,), torch.Generator().manual_seed(H))
    optimal = (bit(states[:, 0], H + 1) == 0).long()  # pi*(s) = 1[bit_{H+1}(s) = 0]
    common = dict(action_spec=Categorical(2), gamma=mdp.gamma)
    td = TensorDict({keys.OBSERVATION: states}, [2048])
    for k in range(1, H + 1):
        planner = BootsPlanner(
            mdp.dynamics, mdp_reward(mdp), indicator_q(H, k, mdp.gamma), horizon=k, **common
        )
        torch.testing.assert_close(planner(td.clone())[keys.ACTION], optimal)
    k = 2
    boots = BootsPlanner(
        mdp.dynamics, mdp_reward(mdp), indicator_q(H, k, mdp.gamma), horizon=k, **common
    )
    greedy = BootsPlanner(
        mdp.dynamics, mdp_reward(mdp), indicator_q(H, k, mdp.gamma), horizon=0, **common
    )
    steps = 3 * H
    boots_return = rollout_returns(mdp, boots, states[:256], steps, mdp.gamma)

    class OptimalPolicy(nn.Module):
        def forward(self, td):
            td[keys.ACTION] = (bit(td[keys.OBSERVATION][:, 0], H + 1) == 0).long()
            return td

    optimal_return = rollout_returns(mdp, OptimalPolicy(), states[:256], steps, mdp.gamma)
    greedy_return = rollout_returns(mdp, greedy, states[:256], steps, mdp.gamma)
    torch.testing.assert_close(boots_return, optimal_return)
    assert greedy_return.mean() < optimal_return.mean() - 0.1


# ------------------------------------------------------------------------------ continuous


class LQR:
    """``s' = A s + B a``, ``r = -(s'Ms + a'Ra)``; exact discounted Q* from the Riccati fixpoint."""

    def __init__(self, gamma: float = 0.9) -> None:
        self.a = torch.tensor([[1.0, 0.2], [0.0, 0.9]], dtype=torch.float64)
        self.b = torch.tensor([[0.0], [0.5]], dtype=torch.float64)
        self.m = torch.eye(2, dtype=torch.float64)
        self.r = torch.tensor([[0.5]], dtype=torch.float64)
        self.gamma = gamma
        p = torch.eye(2, dtype=torch.float64)
        for _ in range(2000):  # value iteration on P converges geometrically
            gain = torch.linalg.solve(
                self.r + gamma * self.b.T @ p @ self.b, gamma * self.b.T @ p @ self.a
            )
            p = (
                self.m
                + gain.T @ self.r @ gain
                + gamma * (self.a - self.b @ gain).T @ p @ (self.a - self.b @ gain)
            )
        self.p, self.gain = p, gain

    def dynamics(self, obs, action):
        return obs @ self.a.T.to(obs) + action @ self.b.T.to(obs)

    def reward(self, obs, action, next_obs):
        cost = ((obs @ self.m.to(obs)) * obs).sum(-1) + ((action @ self.r.to(obs)) * action).sum(-1)
        return -cost.unsqueeze(-1)

    def q(self, obs, action):
        next_obs = self.dynamics(obs, action)
        value = -((next_obs @ self.p.to(obs)) * next_obs).sum(-1, keepdim=True)
        return self.reward(obs, action, next_obs) + self.gamma * value

    def optimal_action(self, obs):
        return -obs @ self.gain.T.to(obs)


def tanh_actor(low: float, high: float, seed: int = 0) -> ProbabilisticActor:
    torch.manual_seed(seed)
    net = nn.Sequential(
        MLP(in_features=2, out_features=2, num_cells=[32], activation_class=nn.ReLU),
        NormalParamExtractor(),
    )
    module = TensorDictModule(net, in_keys=[keys.OBSERVATION], out_keys=["loc", "scale"])
    return ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": low, "high": high},
        spec=Bounded(low=low, high=high, shape=(1,), dtype=torch.float64),
    ).double()


LQR_STATES = torch.tensor([[1.0, -0.5], [-0.3, 0.8], [0.5, 0.5], [0.0, -1.0]], dtype=torch.float64)
FAST_CEM = CEMConfig(num_candidates=300, num_iterations=12, num_elites=30)


@pytest.mark.parametrize(
    ("method", "k", "tol"),
    [
        ("cem_action", 0, 0.02),
        ("cem_action", 2, 0.03),
        ("cem_noise", 2, 0.03),
        ("cem_action_policy_init", 2, 0.03),
        ("cem_noise_keep_elites", 2, 0.03),
        ("cem_noise_authors_cem", 2, 0.03),
    ],
)
def test_cem_finds_lqr_optimum(method, k, tol):
    lqr = LQR()
    spec = Bounded(low=-3.0, high=3.0, shape=(1,), dtype=torch.float64)
    policy = tanh_actor(-3.0, 3.0) if method.startswith(("cem_noise", "cem_action_")) else None
    cem = FAST_CEM
    if method == "cem_action_policy_init":  # action-space CEM started at the policy's plan
        method, cem = "cem_action", dataclasses.replace(FAST_CEM, action_init="policy")
    if method == "cem_noise_keep_elites":  # iCEM's elite memory: 270 new rollouts + 30 kept
        method, cem = "cem_noise", dataclasses.replace(FAST_CEM, keep_elites=30)
    if method == "cem_noise_authors_cem":  # every iteration fully resampled
        method, cem = "cem_noise", dataclasses.replace(FAST_CEM, keep_elites=0)
    planner = BootsPlanner(
        lqr.dynamics,
        lqr.reward,
        lqr.q,
        action_spec=spec,
        horizon=k,
        gamma=lqr.gamma,
        policy=policy,
        method=method,
        cem=cem,
        seed=0,
        compile=False,
    )
    action = planner(TensorDict({keys.OBSERVATION: LQR_STATES}, [4]))[keys.ACTION]
    torch.testing.assert_close(action, lqr.optimal_action(LQR_STATES), atol=tol, rtol=0)


@pytest.mark.parametrize("keep_elites", [0, 30])
@pytest.mark.parametrize("method", ["cem_noise", "cem_action"])
def test_the_recorded_plan_scores_as_the_planned_value(method, keep_elites):
    """``record_plan``: ``last_plan`` is the executed candidate: scored again by
    ``score_candidates`` it gives the value the planner wrote and its first action is the one
    it took; for ``cem_noise`` zero noise scores the policy's own actions."""
    lqr = LQR()
    spec = Bounded(low=-3.0, high=3.0, shape=(1,), dtype=torch.float64)
    planner = BootsPlanner(
        lqr.dynamics, lqr.reward, lqr.q, action_spec=spec, horizon=2, gamma=lqr.gamma,
        policy=tanh_actor(-3.0, 3.0) if method == "cem_noise" else None, method=method,
        cem=dataclasses.replace(FAST_CEM, keep_elites=keep_elites), seed=0, compile=False,
    )  # fmt: skip
    planner.record_plan = True
    out = planner(TensorDict({keys.OBSERVATION: LQR_STATES}, [4]))
    plan = planner.last_plan
    assert plan.shape == (4, 3, 1)  # k + 1 (the terminal action optimised), d
    scores = planner.score_candidates(LQR_STATES, plan[:, None])
    torch.testing.assert_close(scores[:, 0], out["boots", "value"][:, 0])
    if method == "cem_action":
        torch.testing.assert_close(out[keys.ACTION], plan[:, 0].clamp(-3.0, 3.0))
    else:  # zero noise: the policy's deterministic actions, scored through the same objective
        policy_plan = planner.score_candidates(LQR_STATES, torch.zeros_like(plan)[:, None])
        assert torch.all(scores[:, 0] >= policy_plan[:, 0] - 1e-9)  # CEM found no worse


def test_a_cem_iteration_with_kept_elites_refits_to_the_union():
    """`functional.cem_iteration` with ``kept``: the kept candidates join the new ones with
    the scores they had (equal to scoring them afresh), the refit uses the elites of the
    union (checked by sorting), and the next kept set is the union's best."""
    target = torch.tensor([0.3, -0.7])

    def score_fn(roots, samples):  # [M, N, K, d] -> scores [M, N], first action [M, N, d]
        return -(samples - target).pow(2).sum((-1, -2)), samples[..., 0, :]

    gen = torch.Generator().manual_seed(0)
    mean, std = torch.zeros(2, 1, 2), torch.ones(2, 1, 2)
    roots = torch.zeros(2, 1, 1)
    noise = torch.randn(2, 30, 1, 2, generator=gen)
    *_, mean1, std1, kept = functional.cem_iteration(
        roots, noise, mean, std, score_fn, 6, 0.5, num_kept=4
    )
    kept_samples, kept_scores, kept_first = kept
    assert kept_samples.shape == (2, 4, 1, 2)
    torch.testing.assert_close(kept_scores, score_fn(roots, kept_samples)[0])
    torch.testing.assert_close(kept_first, kept_samples[:, :, 0])
    first_scores = score_fn(roots, mean.unsqueeze(1) + std.unsqueeze(1) * noise)[0]
    torch.testing.assert_close(kept_scores, first_scores.sort(1, descending=True).values[:, :4])

    noise2 = torch.randn(2, 26, 1, 2, generator=gen)
    scores, first, mean2, std2, kept2 = functional.cem_iteration(
        roots, noise2, mean1, std1, score_fn, 6, 0.5, kept=kept, num_kept=4
    )
    union = torch.cat([kept_samples, mean1.unsqueeze(1) + std1.unsqueeze(1) * noise2], 1)
    assert scores.shape == (2, 30)
    torch.testing.assert_close(scores, score_fn(roots, union)[0])
    torch.testing.assert_close(first, union[:, :, 0])
    order = scores.argsort(1, descending=True)
    elites = torch.stack([union[m, order[m, :6]] for m in range(2)])
    torch.testing.assert_close(mean2, 0.5 * mean1 + 0.5 * elites.mean(1))
    torch.testing.assert_close(std2, 0.5 * std1 + 0.5 * elites.std(1, correction=0))
    torch.testing.assert_close(kept2[1], scores.sort(1, descending=True).values[:, :4])
    assert (kept2[1][:, 0] >= kept_scores[:, 0]).all()  # the best seen is never lost


def test_kept_elites_roll_out_fewer_candidates_and_execute_the_best_seen():
    """``CEMConfig(keep_elites=E)`` in the planner: the first iteration rolls out ``N``
    candidates, the later ones ``N - E``, and the executed value is the best score of any
    iteration (not only of the last one's new candidates)."""
    lqr = LQR()
    spec = Bounded(low=-3.0, high=3.0, shape=(1,), dtype=torch.float64)
    cem = CEMConfig(num_candidates=40, num_iterations=4, num_elites=8, keep_elites=5)
    planner = BootsPlanner(
        lqr.dynamics, lqr.reward, lqr.q, action_spec=spec, horizon=2, method="cem_action",
        cem=cem, seed=0, compile=False,
    )  # fmt: skip
    rolled_out, best_new = [], []
    score = planner._score_candidates

    def recording(act_fn, roots, samples):
        scores, first = score(act_fn, roots, samples)
        rolled_out.append(samples.shape[1])
        best_new.append(scores.max(1).values)
        return scores, first

    planner._score_candidates = recording
    out = planner(TensorDict({keys.OBSERVATION: LQR_STATES}, [4]))
    assert rolled_out == [40, 35, 35, 35]
    best_seen = torch.stack(best_new).max(0).values
    torch.testing.assert_close(out["boots", "value"].squeeze(-1), best_seen)
    with pytest.raises(ValueError, match="keep_elites must be None or in"):
        CEMConfig(num_elites=8, keep_elites=9).validate()
    with pytest.raises(ValueError, match="keep_elites must be None or in"):
        CEMConfig(num_candidates=8, num_elites=8, keep_elites=8).validate()


def test_policy_initialised_action_cem_starts_at_the_policy_plan():
    """``cem_action`` with ``action_init="policy"``: the initial mean is the policy's
    noise-free actions along its own imagined rollout (checked step by step), so with a
    vanishing std the planner executes the policy's deterministic action."""
    lqr = LQR()
    spec = Bounded(low=-3.0, high=3.0, shape=(1,), dtype=torch.float64)
    policy = tanh_actor(-3.0, 3.0)
    cem = CEMConfig(num_candidates=8, num_iterations=2, num_elites=2, init_std=1e-9)
    planner = BootsPlanner(
        lqr.dynamics, lqr.reward, lqr.q, action_spec=spec, horizon=2, policy=policy,
        method="cem_action", cem=dataclasses.replace(cem, action_init="policy"), compile=False,
    )  # fmt: skip
    plan, spread = planner._policy_plan(LQR_STATES, 3)
    state = LQR_STATES
    for depth in range(3):
        td = policy(TensorDict({keys.OBSERVATION: state}, [4]))
        want = torch.tanh(td["loc"]) * 3.0  # TanhNormal's noise-free action on [-3, 3]
        torch.testing.assert_close(plan[:, depth], want, rtol=0, atol=1e-9)
        # d/dxi 3 tanh(loc + scale xi) at xi = 0, times init_std
        slope = 3.0 * td["scale"] * (1 - torch.tanh(td["loc"]) ** 2)
        torch.testing.assert_close(spread[:, depth], 1e-9 * slope, rtol=1e-5, atol=0)
        state = lqr.dynamics(state, want)
    action = planner(TensorDict({keys.OBSERVATION: LQR_STATES}, [4]))[keys.ACTION]
    torch.testing.assert_close(action, plan[:, 0], rtol=0, atol=1e-6)
    with pytest.raises(ValueError, match="action_init='policy' needs method='cem_action'"):
        BootsPlanner(
            lqr.dynamics, lqr.reward, lqr.q, action_spec=spec, horizon=2, policy=policy,
            method="cem_noise", cem=dataclasses.replace(cem, action_init="policy"), compile=False,
        )  # fmt: skip


def test_policy_prior_at_the_shared_root_equals_per_candidate_evaluation():
    """The root policy is evaluated once per root and broadcast: same actions as per candidate."""
    lqr = LQR()
    spec = Bounded(low=-3.0, high=3.0, shape=(1,), dtype=torch.float64)
    planner = BootsPlanner(
        lqr.dynamics,
        lqr.reward,
        lqr.q,
        action_spec=spec,
        horizon=2,
        policy=tanh_actor(-3, 3),
        compile=False,
    )
    noise = torch.randn(4, 50, 1, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    expanded = LQR_STATES.unsqueeze(1).expand(4, 50, 2)
    shared = planner._policy_action(expanded, noise, 0)
    separate = planner._policy_action(expanded.contiguous(), noise, 0)
    torch.testing.assert_close(shared, separate, rtol=0, atol=1e-12)


def test_cem_twin_q_sac_critics_bounds_and_seed():
    lqr = LQR()

    class Critic(nn.Module):
        def __init__(self, offset: float) -> None:
            super().__init__()
            self.offset = offset

        def forward(self, obs, action):
            return lqr.q(obs, action) + self.offset

    critics = [
        ValueOperator(Critic(off), in_keys=[keys.OBSERVATION, keys.ACTION]) for off in (0.0, 5.0)
    ]
    spec = Bounded(low=-0.05, high=0.05, shape=(1,), dtype=torch.float64)
    policy = tanh_actor(-0.05, 0.05)
    planner = BootsPlanner(
        lqr.dynamics,
        lqr.reward,
        critics,
        action_spec=spec,
        horizon=1,
        gamma=lqr.gamma,
        policy=policy,
        cem=FAST_CEM,
        seed=3,
        compile=False,
    )
    td = TensorDict({keys.OBSERVATION: LQR_STATES}, [4])
    action = planner(td.clone())[keys.ACTION]
    assert ((action >= -0.05) & (action <= 0.05)).all()
    expected = lqr.optimal_action(LQR_STATES).clamp(-0.05, 0.05)
    torch.testing.assert_close(action, expected, atol=0.01, rtol=0)
    planner.reset()
    planner.set_seed(3)
    torch.testing.assert_close(planner(td.clone())[keys.ACTION], action, atol=0, rtol=0)
    # min over the twin Qs is the first critic: the planned value is the offset-free one
    ensemble = lambda obs, act: torch.stack([lqr.q(obs, act), lqr.q(obs, act) + 5.0])  # noqa: E731
    stacked = BootsPlanner(
        lqr.dynamics,
        lqr.reward,
        ensemble,
        action_spec=spec,
        horizon=1,
        gamma=lqr.gamma,
        policy=policy,
        cem=FAST_CEM,
        seed=3,
        compile=False,
    )
    out = stacked(td.clone())
    torch.testing.assert_close(out[keys.ACTION], action, atol=0, rtol=0)


def test_warm_start_shifts_and_resets():
    lqr = LQR()
    spec = Unbounded(shape=(1,), dtype=torch.float64)
    planner = BootsPlanner(
        lqr.dynamics,
        lqr.reward,
        lqr.q,
        action_spec=spec,
        horizon=3,
        gamma=lqr.gamma,
        method="cem_action",
        cem=FAST_CEM,
        seed=0,
        compile=False,
    )
    td = TensorDict(
        {keys.OBSERVATION: LQR_STATES, "is_init": torch.ones(4, 1, dtype=torch.bool)}, [4]
    )
    planner(td.clone())
    mean = planner._mean.clone()
    assert mean.shape == (4, 4, 1)  # K = k + 1: the terminal action is optimised too
    assert (mean[:, -1] == 0).all() and (planner._std[:, -1] == 1).all()
    warm = planner._warm_start(
        td.set("is_init", torch.tensor([[True], [False]] * 2)), 4, 4, LQR_STATES
    )[0]
    torch.testing.assert_close(warm[1], mean[1])
    assert (warm[0] == 0).all()


def test_reparametrise_matches_tanh_normal():
    policy = tanh_actor(-2.0, 2.0)
    td = TensorDict({keys.OBSERVATION: LQR_STATES}, [4])
    dist = policy.get_dist(td)
    torch.testing.assert_close(
        reparametrise(dist, torch.zeros(4, 1, dtype=torch.float64)), dist.deterministic_sample
    )
    noise = torch.randn(4, 1, dtype=torch.float64)
    root = dist.root_dist
    expected = 2.0 * torch.tanh(root.loc + root.scale * noise)
    torch.testing.assert_close(reparametrise(dist, noise), expected)


# ------------------------------------------------------------------------------ bad input


def test_bad_input_errors():
    lqr = LQR()
    spec = Bounded(low=-1.0, high=1.0, shape=(1,), dtype=torch.float64)
    args = (lqr.dynamics, lqr.reward, lqr.q)
    with pytest.raises(ValueError, match="horizon must be an int >= 0"):
        BootsPlanner(*args, action_spec=spec, horizon=-1, compile=False)
    with pytest.raises(ValueError, match="does not fit a continuous"):
        BootsPlanner(*args, action_spec=spec, method="exhaustive")
    with pytest.raises(ValueError, match="needs a policy"):
        BootsPlanner(*args, action_spec=spec, method="cem_noise", compile=False)
    with pytest.raises(ValueError, match="method must be one of"):
        BootsPlanner(*args, action_spec=spec, method="mcts", compile=False)
    wrong_q = TensorDictModule(nn.Linear(2, 2), in_keys=[keys.OBSERVATION], out_keys=["foo"])
    with pytest.raises(KeyError, match="action_value"):
        BootsPlanner(lqr.dynamics, lqr.reward, wrong_q, action_spec=Categorical(2))
    planner = BootsPlanner(*args, action_spec=spec, horizon=1, cem=FAST_CEM, compile=False)
    with pytest.raises(KeyError, match="keys present"):
        planner(TensorDict({"obs": LQR_STATES}, [4]))
    bad_shape = BootsPlanner(
        lambda s, a: s[..., :1],
        lqr.reward,
        lqr.q,
        action_spec=spec,
        horizon=1,
        cem=FAST_CEM,
        compile=False,
    )
    with pytest.raises(ValueError, match="must match"):
        bad_shape(TensorDict({keys.OBSERVATION: LQR_STATES}, [4]))
    needs_steps = BootsPlanner(
        *args, action_spec=spec, horizon=1, max_episode_steps=5, compile=False
    )
    with pytest.raises(KeyError, match="step_count"):
        needs_steps(TensorDict({keys.OBSERVATION: LQR_STATES}, [4]))


def test_nonfinite_raise_or_mask():
    lqr = LQR()
    spec = Bounded(low=-1.0, high=1.0, shape=(1,), dtype=torch.float64)

    def exploding(obs, action):  # NaN for positive actions
        nxt = lqr.dynamics(obs, action)
        return torch.where(action > 0, torch.full_like(nxt, float("nan")), nxt)

    raising = BootsPlanner(
        exploding,
        lqr.reward,
        lqr.q,
        action_spec=spec,
        horizon=1,
        cem=FAST_CEM,
        seed=0,
        compile=False,
    )
    td = TensorDict({keys.OBSERVATION: LQR_STATES}, [4])
    with pytest.raises(ValueError, match="dynamics produced non-finite"):
        raising(td.clone())
    masking = BootsPlanner(
        exploding,
        lqr.reward,
        lqr.q,
        action_spec=spec,
        horizon=1,
        cem=FAST_CEM,
        nonfinite="mask",
        seed=0,
        compile=False,
    )
    action = masking(td.clone())[keys.ACTION]
    assert (action <= 0).all()
    all_nan = BootsPlanner(
        lambda s, a: s * float("nan"),
        lqr.reward,
        lqr.q,
        action_spec=spec,
        horizon=1,
        cem=FAST_CEM,
        nonfinite="mask",
        compile=False,
    )
    with pytest.raises(ValueError, match="every candidate"):
        all_nan(td.clone())
    nan_start = TensorDict({keys.OBSERVATION: LQR_STATES * float("nan")}, [4])
    for horizon in (0, 1):  # the input is named, not the Q-function (k = 0) or the model
        planner = BootsPlanner(
            lqr.dynamics,
            lqr.reward,
            lqr.q,
            action_spec=spec,
            horizon=horizon,
            cem=FAST_CEM,
            compile=False,
        )
        with pytest.raises(ValueError, match="the observation to plan from holds NaN/inf"):
            planner(nan_start.clone())


# ------------------------------------------------------------------------------ model envs


class LQREnv(EnvBase):
    """The LQR as a real TorchRL env; it counts no steps itself (add StepCounter/InitTracker)."""

    def __init__(self, lqr: LQR, seed: int = 0) -> None:
        super().__init__(batch_size=torch.Size([]))
        self.lqr = lqr
        self.observation_spec = Composite(observation=Unbounded((2,), dtype=torch.float64))
        self.action_spec = Bounded(low=-3.0, high=3.0, shape=(1,), dtype=torch.float64)
        self.reward_spec = Unbounded((1,), dtype=torch.float64)
        flag = Categorical(2, (1,), dtype=torch.bool)
        self.full_done_spec = Composite(done=flag.clone(), terminated=flag.clone())
        self._set_seed(seed)

    def _flags(self) -> dict:
        return {
            "done": torch.zeros(1, dtype=torch.bool),
            "terminated": torch.zeros(1, dtype=torch.bool),
        }

    def _reset(self, tensordict=None, **kwargs):
        obs = torch.rand(2, generator=self._generator, dtype=torch.float64) * 2 - 1
        return TensorDict({keys.OBSERVATION: obs, **self._flags()}, [])

    def _step(self, tensordict):
        obs, action = tensordict[keys.OBSERVATION], tensordict[keys.ACTION]
        next_obs = self.lqr.dynamics(obs, action)
        reward = self.lqr.reward(obs, action, next_obs)
        return TensorDict({keys.OBSERVATION: next_obs, keys.REWARD: reward, **self._flags()}, [])

    def _set_seed(self, seed):
        self._generator = torch.Generator().manual_seed(int(seed))


def lqr_done(next_obs: torch.Tensor) -> torch.Tensor:
    """An arbitrary termination, so that done masking is exercised too."""
    return next_obs[..., :1] > 0.4


def lqr_model_env(lqr: LQR, termination=lqr_done) -> LearnedModelEnv:
    spec = Bounded(low=-3.0, high=3.0, shape=(1,), dtype=torch.float64)
    return LearnedModelEnv(lqr.dynamics, lqr.reward, termination, spec, 2, dtype=torch.float64)


@pytest.mark.parametrize("method", ["cem_action", "cem_noise"])
def test_from_model_env_equals_from_env(method):
    """Planning through the model env gives exactly the actions and values of the callables."""
    lqr = LQR()
    model_env = lqr_model_env(lqr)
    common = dict(
        horizon=2,
        gamma=lqr.gamma,
        method=method,
        cem=FAST_CEM,
        seed=0,
        policy=tanh_actor(-3.0, 3.0) if method == "cem_noise" else None,
        compile=False,
    )
    through_env = BootsPlanner.from_model_env(model_env, lqr.q, **common)
    direct = BootsPlanner.from_env(
        model_env,
        lqr.dynamics,
        lqr.reward,
        lqr.q,
        done=lambda obs, action, next_obs: lqr_done(next_obs),
        **common,
    )
    assert through_env.action_spec == direct.action_spec
    for step in range(3):  # the warm start carries over identically
        td = TensorDict(
            {
                keys.OBSERVATION: LQR_STATES + 0.1 * step,
                keys.STEP_COUNT: torch.full((4, 1), step, dtype=torch.long),
            },
            [4],
        )
        a, b = through_env(td.clone()), direct(td.clone())
        torch.testing.assert_close(a[keys.ACTION], b[keys.ACTION], rtol=0, atol=0)
        torch.testing.assert_close(a["boots", "value"], b["boots", "value"], rtol=0, atol=0)


def test_from_model_env_exhaustive_matches_brute_force():
    """A discrete model env: exhaustive planning through it equals enumeration (plain loops)."""
    problem = RandomProblem(3, seed=5)
    obs = torch.rand(4, 2, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    model_env = LearnedModelEnv(
        problem.dynamics,
        problem.reward,
        lambda next_obs: next_obs[..., :1] > 0.6,  # problem.done reads next_obs only
        Categorical(3),
        2,
        dtype=torch.float64,
    )
    planner = BootsPlanner.from_model_env(model_env, problem.q, horizon=3, gamma=0.8, compile=False)
    out = planner(TensorDict({keys.OBSERVATION: obs}, [4]))
    expected = brute_force(problem, obs, 3, 3, 0.8)
    torch.testing.assert_close(out["boots", "value"][:, 0], expected.amax(-1))
    torch.testing.assert_close(out[keys.ACTION], expected.argmax(-1))


def test_from_model_env_plans_real_env_rollouts_without_reset():
    """`real_env.rollout(n, planner)` twice: episode 2 starts as a fresh planner would."""
    lqr = LQR()
    model_env = lqr_model_env(lqr, termination=None)

    def make_planner():
        return BootsPlanner.from_model_env(
            model_env,
            lqr.q,
            horizon=2,
            gamma=lqr.gamma,
            method="cem_action",
            cem=FAST_CEM,
            seed=0,
            compile=False,
        )

    for tracker in (StepCounter, InitTracker):
        env = TransformedEnv(LQREnv(lqr, seed=1), tracker())
        check_env_specs(env)
        planner = make_planner()
        first = env.rollout(6, planner)
        second = env.rollout(6, planner)
        assert first.batch_size == second.batch_size == (6,)
        assert not torch.equal(first[keys.OBSERVATION][0], second[keys.OBSERVATION][0])
        fresh = make_planner()(second[0].exclude(keys.ACTION, "boots", keys.NEXT))
        torch.testing.assert_close(second[keys.ACTION][0], fresh[keys.ACTION], rtol=0, atol=0)
        # and the rest of the episode as well: the fresh planner replays episode 2 exactly
        replay = make_planner()
        for t in range(6):
            action = replay(second[t].exclude(keys.ACTION, "boots", keys.NEXT))[keys.ACTION]
            torch.testing.assert_close(second[keys.ACTION][t], action, rtol=0, atol=0)
        # near the LQR optimum from every state on the way
        expected = lqr.optimal_action(second[keys.OBSERVATION])
        torch.testing.assert_close(second[keys.ACTION], expected, atol=0.05, rtol=0)


def test_warm_start_without_episode_keys_warns_once():
    lqr = LQR()
    planner = BootsPlanner.from_model_env(
        lqr_model_env(lqr),
        lqr.q,
        horizon=1,
        method="cem_action",
        cem=FAST_CEM,
        seed=0,
        compile=False,
    )
    td = TensorDict({keys.OBSERVATION: LQR_STATES}, [4])
    planner(td.clone())
    with pytest.warns(UserWarning, match="InitTracker"):
        planner(td.clone())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        planner(td.clone())  # once only


def test_from_model_env_errors():
    lqr = LQR()
    real_env = LQREnv(lqr)
    with pytest.raises(TypeError, match="ModelBasedEnvBase.*LQREnv.*from_env"):
        BootsPlanner.from_model_env(real_env, lqr.q, compile=False)
    with pytest.raises(TypeError, match="from_model_env"):
        BootsPlanner(
            lqr_model_env(lqr), lqr.reward, lqr.q, action_spec=real_env.action_spec, compile=False
        )
    with pytest.raises(TypeError, match=r"do not pass \['done'\]"):
        BootsPlanner.from_model_env(lqr_model_env(lqr), lqr.q, done=lqr_done, compile=False)
    with pytest.raises(KeyError, match="no observation 'obs'"):
        BootsPlanner.from_model_env(lqr_model_env(lqr), lqr.q, observation_key="obs", compile=False)
    with pytest.raises(TypeError, match="needs dynamics and reward"):
        BootsPlanner(None, None, lqr.q, action_spec=real_env.action_spec, compile=False)


def test_world_model_dynamics_use_the_tensor_path():
    """A WorldModel as dynamics: same plan as its plain callable, no tensordict per step."""
    model = DeltaMLPDynamics(2, 1, cells=(16,)).double()
    lqr = LQR()
    spec = Bounded(low=-3.0, high=3.0, shape=(1,), dtype=torch.float64)
    common = dict(action_spec=spec, horizon=2, method="cem_action", cem=FAST_CEM, seed=0)
    common["compile"] = False
    td = TensorDict({keys.OBSERVATION: LQR_STATES}, [4])
    as_module = BootsPlanner(model, lqr.reward, lqr.q, **common)(td.clone())
    as_lambda = BootsPlanner(lambda s, a: model(s, a), lqr.reward, lqr.q, **common)(td.clone())
    torch.testing.assert_close(as_module[keys.ACTION], as_lambda[keys.ACTION], rtol=0, atol=0)


def test_planner_config_is_the_one_home_of_the_settings():
    """``PlannerConfig``: frozen, its ``"auto"`` choices resolved for the action space in
    ``planner.config``, keyword settings override a given config, and bad settings raise
    naming the field (unknown ones listing the valid names)."""
    lqr = LQR()
    spec = Bounded(low=-1.0, high=1.0, shape=(1,), dtype=torch.float64)
    planner = BootsPlanner(lqr.dynamics, lqr.reward, lqr.q, action_spec=spec, horizon=2)
    assert planner.config.method == "cem_action" and planner.config.terminal_action == "optimise"
    assert planner.config.cem.keep_elites == 50 and planner.config.compile  # measured best
    with pytest.raises(dataclasses.FrozenInstanceError):
        planner.config.horizon = 3
    given = PlannerConfig(horizon=3, cem=CEMConfig(num_candidates=8, num_elites=4))
    planner = BootsPlanner(
        lqr.dynamics, lqr.reward, lqr.q, action_spec=spec, config=given, horizon=1,
        cem={"num_iterations": 2},
    )  # fmt: skip
    assert planner.horizon == 1 and planner.cem.num_iterations == 2
    assert planner.cem.num_candidates == 8 and planner.cem.keep_elites == 4  # min(E, N - 1)
    assert CEMConfig(num_candidates=4, num_elites=4).kept_elites == 3
    with pytest.raises(ValueError, match="max_episode_steps must be an int >= 1"):
        PlannerConfig(max_episode_steps=0).validate()
    with pytest.raises(ValueError, match="cem.keep_elites must be None or in"):
        PlannerConfig(cem=CEMConfig(num_elites=4, keep_elites=5)).validate()
    with pytest.raises(TypeError, match=r"unknown planner setting\(s\) \['horizn'\]; valid"):
        BootsPlanner(lqr.dynamics, lqr.reward, lqr.q, action_spec=spec, horizn=2)
    with pytest.raises(ValueError, match="does not fit a continuous action spec"):
        BootsPlanner(lqr.dynamics, lqr.reward, lqr.q, action_spec=spec, method="exhaustive")


# ------------------------------------------------------------- model members (ensembles)


def test_reduce_member_returns_exact():
    returns = torch.tensor([[[1.0], [3.0], [-2.0], [4.0]]])  # candidates (1, 3) and (-2, 4)
    mean = functional.reduce_member_returns(returns, 2, "mean")
    worst = functional.reduce_member_returns(returns, 2, "min")
    lcb = functional.reduce_member_returns(returns, 2, "lcb", lcb_coef=0.5)
    torch.testing.assert_close(mean, torch.tensor([[[2.0], [1.0]]]))
    torch.testing.assert_close(worst, torch.tensor([[[1.0], [-2.0]]]))
    torch.testing.assert_close(lcb, torch.tensor([[[1.5], [-0.5]]]))  # std 1 and 3
    with pytest.raises(ValueError, match="member reduction"):
        functional.reduce_member_returns(returns, 2, "max")


class DisagreeingMembers:
    """Two 'members' by row parity, as an ensemble with ``prediction="trajectory"`` and two
    elites: even rows ``s' = s + a``, odd rows ``s' = s - a + 0.5`` (they disagree on a)."""

    def __call__(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        rows = torch.arange(obs[..., 0].numel()).reshape(obs.shape[:-1]).unsqueeze(-1)
        return torch.where(rows % 2 == 0, obs + action, obs - action + 0.5)


@pytest.mark.parametrize("reduction", ["mean", "min", "lcb"])
def test_member_reductions_pick_the_action_their_objective_prefers(reduction):
    """Reward ``s'``, k = 1, Q = 0, a in [-1, 1]: the members' returns are ``s + a`` and
    ``s - a + 0.5``. Their mean, ``s + 0.25``, does not depend on ``a``; their min and
    their ``lcb`` (c = 1: ``s + 0.25 - |a - 0.25|``) are both largest at ``a = 0.25``, where
    the members agree, with value ``s + 0.25``. CEM (2000 x 8) must land there."""
    planner = BootsPlanner(
        DisagreeingMembers(),
        lambda s, a, s2: s2,
        lambda s, a: torch.zeros(*s.shape[:-1], 1),
        action_spec=Bounded(-1.0, 1.0, (1,)),
        horizon=1,
        gamma=1.0,
        method="cem_action",
        terminal_action="previous",
        cem=CEMConfig(num_candidates=2000, num_iterations=8, num_elites=100),
        model_members=2,
        member_reduction=reduction,
        seed=0,
        compile=False,
    )
    out = planner(TensorDict({keys.OBSERVATION: torch.zeros(3, 1)}, [3]))
    value = out[planner.planner_key, "value"]
    if reduction == "mean":  # every action scores exactly s + 0.25
        torch.testing.assert_close(value, torch.full((3, 1), 0.25))
        return
    torch.testing.assert_close(out[keys.ACTION], torch.full((3, 1), 0.25), atol=0.02, rtol=0)
    torch.testing.assert_close(value, torch.full((3, 1), 0.25), atol=0.02, rtol=0)


def test_one_member_equals_the_plain_planner():
    """``model_members=E`` with identical members gives the plain planner's plan exactly."""
    common = dict(
        action_spec=Bounded(-1.0, 1.0, (1,)),
        horizon=2,
        method="cem_action",
        cem=CEMConfig(num_candidates=64, num_iterations=3, num_elites=8),
        seed=0,
        compile=False,
    )
    dynamics = lambda s, a: 0.9 * s + a  # noqa: E731
    reward = lambda s, a, s2: -s2.pow(2)  # noqa: E731
    q = lambda s, a: -s.pow(2)  # noqa: E731
    plain = BootsPlanner(dynamics, reward, q, **common)
    members = BootsPlanner(dynamics, reward, q, model_members=3, member_reduction="min", **common)
    obs = torch.randn(4, 1, generator=torch.Generator().manual_seed(1))
    a = plain(TensorDict({keys.OBSERVATION: obs}, [4]))
    b = members(TensorDict({keys.OBSERVATION: obs}, [4]))
    torch.testing.assert_close(a[keys.ACTION], b[keys.ACTION])
    torch.testing.assert_close(a[plain.planner_key, "value"], b[plain.planner_key, "value"])
    with pytest.raises(ValueError, match="needs a continuous planner"):
        BootsPlanner(dynamics, reward, q, action_spec=Categorical(2), model_members=2)
    with pytest.raises(ValueError, match="member_reduction must be one of"):
        BootsPlanner(dynamics, reward, q, member_reduction="max", **common)


def test_autocast_bfloat16_plans_in_bf16_and_stays_near_the_optimum():
    """``autocast="bfloat16"``: the model's matmuls run in bf16 (seen inside the dynamics),
    the value comes back float32, and CEM still finds the LQR optimum to bf16 precision;
    ``autocast=None`` keeps a caller's ``torch.autocast`` on (it used to switch it off)."""
    lqr = LQR()
    seen = []

    def dynamics(obs, action):
        seen.append((torch.is_autocast_enabled("cpu"), (obs @ obs.new_ones(2, 2)).dtype))
        return lqr.dynamics(obs, action)

    spec = Bounded(low=-3.0, high=3.0, shape=(1,), dtype=torch.float32)
    states = LQR_STATES.float()
    plans = {}
    for autocast in (None, "bfloat16"):
        seen.clear()
        planner = BootsPlanner(
            dynamics, lqr.reward, lqr.q, action_spec=spec, horizon=2, gamma=lqr.gamma,
            method="cem_action", cem=FAST_CEM, seed=0, autocast=autocast, compile=False,
        )  # fmt: skip
        out = planner(TensorDict({keys.OBSERVATION: states}, [4]))
        assert out["boots", "value"].dtype == torch.float32
        plans[autocast] = out[keys.ACTION]
        expected = (True, torch.bfloat16) if autocast else (False, torch.float32)
        assert set(seen) == {expected}
        if autocast is None:  # the caller's own autocast is kept, not switched off
            seen.clear()
            with torch.autocast("cpu", dtype=torch.bfloat16):
                ambient = planner(TensorDict({keys.OBSERVATION: states}, [4]))
            assert set(seen) == {(True, torch.bfloat16)}
            assert ambient["boots", "value"].dtype == torch.float32
    optimum = lqr.optimal_action(states.double()).float()
    torch.testing.assert_close(plans[None], optimum, atol=0.03, rtol=0)
    torch.testing.assert_close(plans["bfloat16"], optimum, atol=0.06, rtol=0)
    with pytest.raises(ValueError, match="autocast"):
        BootsPlanner(dynamics, lqr.reward, lqr.q, action_spec=spec, autocast="int8", compile=False)


def test_compiled_or_eager_keeps_more_graphs_than_dynamos_default_during_its_calls():
    """``CompiledOrEager(recompile_limit=N)``: up to ``N`` graphs of one function (the planner
    asks 64: one per shape, horizon, method and first / later iteration), where dynamo's
    default of 8 would run the 9th shape eagerly; its global limit is restored after."""
    import torch._dynamo.config as dynamo_config
    from torch._dynamo.utils import counters

    from boots_trl.compile import CompiledOrEager

    def graphs_for_ten_shapes(double, limit):  # each call its own function: its own graphs
        fn = CompiledOrEager(double, "t", "off", limit, backend="eager", dynamic=False)
        counters.clear()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # dynamo's warning at its limit
            for n in range(1, 11):
                torch.testing.assert_close(fn(torch.ones(n)), torch.full((n,), 2.0))
        return counters["stats"]["unique_graphs"]

    default = dynamo_config.recompile_limit
    assert graphs_for_ten_shapes(lambda x: x * 2, None) == default == 8
    assert graphs_for_ten_shapes(lambda x: x + x, 16) == 10
    assert dynamo_config.recompile_limit == default


def test_library_inductor_options_are_public_ones():
    """The library compiles the CEM iteration with public inductor options only (the graph
    passes through inductor's private API are a bench experiment, bench/inductor_passes.py)."""
    from boots_trl.compile import inference_options

    assert inference_options("cpu") == {"cpp_wrapper": True}
    assert inference_options("cuda") == {}


def test_compiled_rollouts_plan_as_eager_in_one_graph():
    """``compile=True``: the same actions and values as eager planning over an episode (warm
    start included), one compiled graph shared by every call and planner instance, and
    non-finite model outputs still raise."""
    from torch._dynamo.utils import counters

    torch.manual_seed(0)
    model = MLP(in_features=3, out_features=2, num_cells=[16], activation_class=nn.Tanh)

    def dynamics(obs, action):
        return obs + 0.1 * model(torch.cat([obs, action], -1))

    class Critic(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.net = MLP(in_features=3, out_features=1, num_cells=[16])

        def forward(self, obs, action):
            return self.net(torch.cat([obs, action], -1))

    critics = [ValueOperator(Critic(), in_keys=[keys.OBSERVATION, keys.ACTION]) for _ in range(2)]
    spec = Bounded(low=-1.0, high=1.0, shape=(1,))
    policy = tanh_actor(-1.0, 1.0).float()
    cem = CEMConfig(num_candidates=64, num_iterations=3, num_elites=8, keep_elites=0)

    def make(compile):
        return BootsPlanner(
            dynamics, lambda s, a, n: -n.pow(2).sum(-1, keepdim=True), critics,
            action_spec=spec, horizon=3, policy=policy, cem=cem, seed=0, compile=compile,
        )  # fmt: skip

    states = LQR_STATES.float()
    eager, compiled = make(False), make(True)
    counters.clear()
    for step in range(3):
        td = TensorDict({keys.OBSERVATION: states, keys.STEP_COUNT: torch.full((4, 1), step)}, [4])
        want, got = eager(td.clone()), compiled(td.clone())
        torch.testing.assert_close(got[keys.ACTION], want[keys.ACTION], atol=1e-5, rtol=0)
        value, expected = got["boots", "value"], want["boots", "value"]
        torch.testing.assert_close(value, expected, atol=1e-4, rtol=1e-5)
    make(True)(td.clone())  # a second planner reuses the graph
    assert counters["stats"]["unique_graphs"] == 1
    # kept elites (CEMConfig.keep_elites): two more graphs, the first iteration and the later
    # ones (N - E new candidates plus the kept), planning as eager
    cem = dataclasses.replace(cem, keep_elites=4)
    eager, compiled = make(False), make(True)
    want, got = eager(td.clone()), compiled(td.clone())
    torch.testing.assert_close(got[keys.ACTION], want[keys.ACTION], atol=1e-5, rtol=0)
    torch.testing.assert_close(got["boots", "value"], want["boots", "value"], atol=1e-4, rtol=1e-5)
    assert counters["stats"]["unique_graphs"] == 3
    # a machine where compiling fails (no C++ compiler): one warning, then eager planning
    from torch._dynamo.exc import BackendCompilerFailed

    def broken(*args):
        raise BackendCompilerFailed(broken, RuntimeError("no C++ compiler"), None)

    fallback = make(True)
    fallback._iteration_fn(states.device).compiled = broken
    with pytest.warns(RuntimeWarning, match="no C.. compiler.*running eagerly"):
        planned = fallback(td.clone())
    torch.testing.assert_close(planned[keys.ACTION], make(False)(td.clone())[keys.ACTION])
    model[0].bias.data[0] = float("nan")
    with pytest.raises(ValueError, match="dynamics produced non-finite"):
        compiled(td.clone())
