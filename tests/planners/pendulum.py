"""``Pendulum-v1`` as batched torch functions (checked against gymnasium in
``tests/planners/test_boots.py``) and the return of a ``cem_action`` planner on it;
``bench/kept_elites.py`` uses it too."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import Bounded

from boots_trl.planners import BootsPlanner, CallableTransition, CEMConfig

MAX_SPEED, MAX_TORQUE, DT, G = 8.0, 2.0, 0.05, 10.0


def pendulum_dynamics(obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """``Pendulum-v1``'s step on ``[cos th, sin th, thdot]`` (m = l = 1, g = 10)."""
    th = torch.atan2(obs[..., 1], obs[..., 0])
    u = action[..., 0].clamp(-MAX_TORQUE, MAX_TORQUE)
    thdot = (obs[..., 2] + (3 * G / 2 * torch.sin(th) + 3.0 * u) * DT).clamp(-MAX_SPEED, MAX_SPEED)
    th = th + thdot * DT
    return torch.stack([torch.cos(th), torch.sin(th), thdot], -1)


def pendulum_reward(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor):
    """``-(th^2 + 0.1 thdot^2 + 0.001 u^2)`` of the state the action is taken in."""
    th = torch.atan2(obs[..., 1], obs[..., 0])
    u = action[..., 0].clamp(-MAX_TORQUE, MAX_TORQUE)
    return -(th**2 + 0.1 * obs[..., 2] ** 2 + 0.001 * u**2).unsqueeze(-1)


def _gym_at(th: float, thdot: float):
    env = gym.make("Pendulum-v1")
    env.reset(seed=0)
    env.unwrapped.state = np.array([th, thdot])
    return env, np.array([math.cos(th), math.sin(th), thdot], dtype=np.float32)


def pendulum_return(
    cem: CEMConfig, start: tuple[float, float] = (math.pi, 0.0), steps: int = 200
) -> float:
    """Return of ``steps`` real pendulum steps from ``start = (theta, theta_dot)`` planned by
    ``cem_action`` (k = 25, Q = 0); the default start hangs at rest: it needs a swing-up.
    ``bench/kept_elites.py`` uses it too."""
    env, obs = _gym_at(*start)
    planner = BootsPlanner(
        CallableTransition(pendulum_dynamics, pendulum_reward),
        lambda obs, action: torch.zeros(*obs.shape[:-1], 1),
        action_spec=Bounded(-MAX_TORQUE, MAX_TORQUE, (1,)),
        horizon=25,
        gamma=1.0,
        method="cem_action",
        cem=cem,
        seed=0,
        compile=False,
    )
    total = 0.0
    for t in range(steps):
        td = TensorDict(
            {"observation": torch.tensor(obs)[None], "step_count": torch.tensor([[t]])}, [1]
        )
        obs, reward, *_ = env.step(planner(td)["action"][0].numpy())
        total += float(reward)
    return total
