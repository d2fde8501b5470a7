"""`BootsPlanner` (`boots_trl/planners/boots.py`): exact answers first (brute force,
exact Q*, LQR), continuous CEM that does not stall (a pendulum swing-up with the true
dynamics), bad input, model members, autocast and compiling."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import Bounded, Categorical, OneHot, Unbounded
from torchrl.modules import MLP, QValueActor, ValueOperator

from boots_trl import keys
from boots_trl.envs import PiecewiseLinearMDPEnv, expressivity_mdp, paper_semi_rand_mdp
from boots_trl.piecewise import optimal_q_module, solve
from boots_trl.planners import BootsPlanner, CallableTransition, CEMConfig
from tests.planners.helpers import (
    FAST_CEM,
    LQR,
    LQR_STATES,
    RandomProblem,
    brute_force,
    lqr_model_env,
    tanh_actor,
)
from tests.planners.pendulum import _gym_at, pendulum_dynamics, pendulum_return, pendulum_reward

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


# ------------------------------------------------------------------------------ discrete search


def test_beam_search_exact_when_wide_and_bounded_when_narrow():
    problem = RandomProblem(3, seed=3)
    obs = torch.rand(6, 2, generator=torch.Generator().manual_seed(2), dtype=torch.float64)
    exact = brute_force(problem, obs, 3, 4, 0.9)
    common = dict(action_spec=Categorical(3), horizon=4, gamma=0.9)
    transition = CallableTransition(problem.dynamics, problem.reward, problem.done)
    wide = BootsPlanner(transition, problem.q, method="beam", beam_width=27, **common)
    out = wide(TensorDict({keys.OBSERVATION: obs}, [6]))
    torch.testing.assert_close(out["boots", "value"][:, 0], exact.amax(-1))
    narrow = BootsPlanner(
        transition,
        problem.q,
        method="beam",
        beam_width=2,
        **common,
    )
    value = narrow(TensorDict({keys.OBSERVATION: obs}, [6]))["boots", "value"][:, 0]
    assert (value <= exact.amax(-1) + 1e-12).all()


def test_exhaustive_memory_guard_and_batch_shapes():
    problem = RandomProblem(2)

    def planner(**settings):
        transition = CallableTransition(problem.dynamics, problem.reward)
        return BootsPlanner(transition, problem.q, action_spec=Categorical(2), **settings)

    obs = torch.rand(8, 2, dtype=torch.float64)
    with pytest.raises(ValueError, match="beam_width"):
        planner(horizon=10, max_memory_bytes=10**5)(TensorDict({keys.OBSERVATION: obs}, [8]))
    deep = planner(horizon=10, max_memory_bytes=2**31)
    flat = deep(TensorDict({keys.OBSERVATION: obs}, [8]))[keys.ACTION]
    nested = deep(TensorDict({keys.OBSERVATION: obs.reshape(2, 4, 2)}, [2, 4]))[keys.ACTION]
    assert nested.shape == (2, 4)
    torch.testing.assert_close(nested.reshape(-1), flat)
    index = planner(horizon=2)(TensorDict({keys.OBSERVATION: obs}, [8]))[keys.ACTION]
    one_hot = BootsPlanner(  # one-hot specs: the model callables receive one-hot actions
        CallableTransition(
            lambda s, a: problem.dynamics(s, a.argmax(-1)),
            lambda s, a, n: problem.reward(s, a.argmax(-1), n),
        ),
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
        CallableTransition(mdp.dynamics, mdp_reward(mdp)),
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
        CallableTransition(mdp.dynamics, mdp_reward(mdp)),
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
        CallableTransition(mdp.dynamics, mdp_reward(mdp)),
        actor,
        action_spec=Categorical(2),
        horizon=0,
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
            CallableTransition(mdp.dynamics, mdp_reward(mdp)),
            indicator_q(H, k, mdp.gamma),
            horizon=k,
            **common,
        )
        torch.testing.assert_close(planner(td.clone())[keys.ACTION], optimal)
    k = 2
    boots = BootsPlanner(
        CallableTransition(mdp.dynamics, mdp_reward(mdp)),
        indicator_q(H, k, mdp.gamma),
        horizon=k,
        **common,
    )
    greedy = BootsPlanner(
        CallableTransition(mdp.dynamics, mdp_reward(mdp)),
        indicator_q(H, k, mdp.gamma),
        horizon=0,
        **common,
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
        CallableTransition(lqr.dynamics, lqr.reward),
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
        CallableTransition(lqr.dynamics, lqr.reward),
        lqr.q,
        action_spec=spec,
        horizon=2,
        gamma=lqr.gamma,
        policy=tanh_actor(-3.0, 3.0) if method == "cem_noise" else None,
        method=method,
        cem=dataclasses.replace(FAST_CEM, keep_elites=keep_elites),
        seed=0,
        compile=False,
    )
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


def test_kept_elites_roll_out_fewer_candidates_and_execute_the_best_seen():
    """``CEMConfig(keep_elites=E)`` in the planner: the first iteration rolls out ``N``
    candidates, the later ones ``N - E``, and the executed value is the best score of any
    iteration (not only of the last one's new candidates)."""
    lqr = LQR()
    spec = Bounded(low=-3.0, high=3.0, shape=(1,), dtype=torch.float64)
    cem = CEMConfig(num_candidates=40, num_iterations=4, num_elites=8, keep_elites=5)
    planner = BootsPlanner(
        CallableTransition(lqr.dynamics, lqr.reward),
        lqr.q,
        action_spec=spec,
        horizon=2,
        method="cem_action",
        cem=cem,
        seed=0,
        compile=False,
    )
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
        CallableTransition(lqr.dynamics, lqr.reward),
        lqr.q,
        action_spec=spec,
        horizon=2,
        policy=policy,
        method="cem_action",
        cem=dataclasses.replace(cem, action_init="policy"),
        compile=False,
    )
    plan, spread = planner.model.policy_plan(LQR_STATES, 3, planner.config.horizon, cem.init_std)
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
            CallableTransition(lqr.dynamics, lqr.reward),
            lqr.q,
            action_spec=spec,
            horizon=2,
            policy=policy,
            method="cem_noise",
            cem=dataclasses.replace(cem, action_init="policy"),
            compile=False,
        )


def test_policy_prior_at_the_shared_root_equals_per_candidate_evaluation():
    """The root policy is evaluated once per root and broadcast: same actions as per candidate."""
    lqr = LQR()
    spec = Bounded(low=-3.0, high=3.0, shape=(1,), dtype=torch.float64)
    planner = BootsPlanner(
        CallableTransition(lqr.dynamics, lqr.reward),
        lqr.q,
        action_spec=spec,
        horizon=2,
        policy=tanh_actor(-3, 3),
        compile=False,
    )
    noise = torch.randn(4, 50, 1, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    expanded = LQR_STATES.unsqueeze(1).expand(4, 50, 2)
    shared = planner.model.policy_action(expanded, noise, 0)
    separate = planner.model.policy_action(expanded.contiguous(), noise, 0)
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
        CallableTransition(lqr.dynamics, lqr.reward),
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
        CallableTransition(lqr.dynamics, lqr.reward),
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
        CallableTransition(lqr.dynamics, lqr.reward),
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
    mean = planner.search.mean.clone()
    assert mean.shape == (4, 4, 1)  # K = k + 1: the terminal action is optimised too
    assert (mean[:, -1] == 0).all() and (planner.search.std[:, -1] == 1).all()
    starts = torch.tensor([True, False] * 2)
    warm = planner.search.warm_start(starts, 4, LQR_STATES)[0]
    torch.testing.assert_close(warm[1], mean[1])
    assert (warm[0] == 0).all()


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


# ------------------------------------------------------------------------------ pendulum


def test_the_torch_pendulum_is_the_simulator():
    rng = np.random.default_rng(0)
    for _ in range(50):
        th, thdot, u = rng.uniform(-math.pi, math.pi), rng.uniform(-8, 8), rng.uniform(-3, 3)
        env, obs = _gym_at(th, thdot)
        next_obs, reward, *_ = env.step(np.array([u], dtype=np.float32))
        obs_t, action = (
            torch.tensor(obs, dtype=torch.float64),
            torch.tensor([u], dtype=torch.float64),
        )
        torch.testing.assert_close(
            pendulum_dynamics(obs_t, action), torch.tensor(next_obs, dtype=torch.float64),
            atol=1e-5, rtol=0,
        )  # fmt: skip
        assert float(pendulum_reward(obs_t, action, None)) == pytest.approx(reward, abs=1e-5)


def test_default_cem_swings_the_pendulum_up_where_the_carried_std_stalls():
    default = pendulum_return(CEMConfig(num_candidates=500, num_iterations=10, num_elites=50))
    carried = pendulum_return(
        CEMConfig(num_candidates=500, num_iterations=10, num_elites=50, warm_start_std="carry")
    )
    # upright after the swing-up costs ~0 per step; hanging down costs ~-pi^2 = -9.9 per step
    assert default > -500, default
    assert carried < -1000, carried


# ------------------------------------------------------------------------------ bad input


def test_bad_input_errors():
    lqr = LQR()
    spec = Bounded(low=-1.0, high=1.0, shape=(1,), dtype=torch.float64)
    args = (CallableTransition(lqr.dynamics, lqr.reward), lqr.q)
    with pytest.raises(ValueError, match="horizon must be an int >= 0"):
        BootsPlanner(*args, action_spec=spec, horizon=-1, compile=False)
    with pytest.raises(ValueError, match="needs a policy"):
        BootsPlanner(*args, action_spec=spec, method="cem_noise", compile=False)
    with pytest.raises(ValueError, match="method must be one of"):
        BootsPlanner(*args, action_spec=spec, method="mcts", compile=False)
    wrong_q = TensorDictModule(nn.Linear(2, 2), in_keys=[keys.OBSERVATION], out_keys=["foo"])
    with pytest.raises(KeyError, match="action_value"):
        BootsPlanner(
            CallableTransition(lqr.dynamics, lqr.reward), wrong_q, action_spec=Categorical(2)
        )
    planner = BootsPlanner(*args, action_spec=spec, horizon=1, cem=FAST_CEM, compile=False)
    with pytest.raises(KeyError, match="keys present"):
        planner(TensorDict({"obs": LQR_STATES}, [4]))
    bad_shape = BootsPlanner(
        CallableTransition(lambda s, a: s[..., :1], lqr.reward),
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
        CallableTransition(exploding, lqr.reward),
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
        CallableTransition(exploding, lqr.reward),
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
        CallableTransition(lambda s, a: s * float("nan"), lqr.reward),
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
            CallableTransition(lqr.dynamics, lqr.reward),
            lqr.q,
            action_spec=spec,
            horizon=horizon,
            cem=FAST_CEM,
            compile=False,
        )
        with pytest.raises(ValueError, match="the observation to plan from holds NaN/inf"):
            planner(nan_start.clone())


# ------------------------------------------------------------- model members (ensembles)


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
        CallableTransition(DisagreeingMembers(), lambda s, a, s2: s2),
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
    plain = BootsPlanner(CallableTransition(dynamics, reward), q, **common)
    members = BootsPlanner(
        CallableTransition(dynamics, reward), q, model_members=3, member_reduction="min", **common
    )
    obs = torch.randn(4, 1, generator=torch.Generator().manual_seed(1))
    a = plain(TensorDict({keys.OBSERVATION: obs}, [4]))
    b = members(TensorDict({keys.OBSERVATION: obs}, [4]))
    torch.testing.assert_close(a[keys.ACTION], b[keys.ACTION])
    torch.testing.assert_close(a[plain.planner_key, "value"], b[plain.planner_key, "value"])
    with pytest.raises(ValueError, match="needs a continuous planner"):
        BootsPlanner(
            CallableTransition(dynamics, reward), q, action_spec=Categorical(2), model_members=2
        )
    with pytest.raises(ValueError, match="member_reduction must be one of"):
        BootsPlanner(CallableTransition(dynamics, reward), q, member_reduction="max", **common)


# ------------------------------------------------------------------ precision, compiling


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
            CallableTransition(dynamics, lqr.reward),
            lqr.q,
            action_spec=spec,
            horizon=2,
            gamma=lqr.gamma,
            method="cem_action",
            cem=FAST_CEM,
            seed=0,
            autocast=autocast,
            compile=False,
        )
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
        BootsPlanner(
            CallableTransition(dynamics, lqr.reward),
            lqr.q,
            action_spec=spec,
            autocast="int8",
            compile=False,
        )


def test_compiled_rollouts_plan_as_eager_in_one_graph(monkeypatch):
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
            CallableTransition(dynamics, lambda s, a, n: -n.pow(2).sum(-1, keepdim=True)), critics,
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
    bias = model[0].bias.data[0].item()
    model[0].bias.data[0] = float("nan")
    with pytest.raises(ValueError, match="dynamics produced non-finite"):
        compiled(td.clone())
    model[0].bias.data[0] = bias
    # a machine where compiling fails (no C++ compiler): one warning, then eager planning
    from boots_trl.planners.cem import compiled_iteration

    def broken(*args):
        raise RuntimeError("no C++ compiler")

    fallback = make(True)
    monkeypatch.setattr(compiled_iteration(states.device, fallback.config), "compiled", broken)
    with pytest.warns(RuntimeWarning, match="no C.. compiler.*running eagerly"):
        planned = fallback(td.clone())
    torch.testing.assert_close(planned[keys.ACTION], make(False)(td.clone())[keys.ACTION])
