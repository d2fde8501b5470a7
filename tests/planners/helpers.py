"""Problems with exact answers shared by the planner tests: small random discrete
problems and their brute-force values, an LQR with its exact Q*, a TanhNormal actor and
the LQR as a model env."""

from __future__ import annotations

import itertools

import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.data import Bounded
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal

from boots_trl import keys
from boots_trl.envs import LearnedModelEnv
from boots_trl.planners import CEMConfig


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


def lqr_done(next_obs: torch.Tensor) -> torch.Tensor:
    """An arbitrary termination, so that done masking is exercised too."""
    return next_obs[..., :1] > 0.4


def lqr_model_env(lqr: LQR, termination=lqr_done) -> LearnedModelEnv:
    spec = Bounded(low=-3.0, high=3.0, shape=(1,), dtype=torch.float64)
    return LearnedModelEnv(lqr.dynamics, lqr.reward, termination, spec, 2, dtype=torch.float64)
