"""Monte-Carlo estimate of a policy's return in a piecewise-linear MDP (`sec:preliminary`).

``eta(pi) = E_{s_0 ~ U(0,1)} sum_{t < T} gamma^t r(s_t, pi(s_t))`` estimated by running many
start states at once in one batched :class:`~boots_trl.envs.PiecewiseLinearMDPEnv`. The exact
counterpart for piecewise-constant policies is :func:`boots_trl.piecewise.evaluate_policy`.

Here, in ``boots_trl.envs``, above the exact maths of ``boots_trl.piecewise`` it builds on.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import torch

from boots_trl.keys import ACTION, NEXT, OBSERVATION, REWARD, STEP_COUNT
from boots_trl.piecewise.functions import PiecewiseConstant

if TYPE_CHECKING:
    from tensordict.nn import TensorDictModuleBase

    from boots_trl.envs.piecewise_mdp import PiecewiseLinearMDP  # noqa: F401

    PolicyLike = (
        TensorDictModuleBase
        | PiecewiseConstant
        | Sequence[PiecewiseConstant]
        | Callable[[torch.Tensor], torch.Tensor]
    )

__all__ = ["MonteCarloEstimate", "monte_carlo_return"]


@dataclass(frozen=True)
class MonteCarloEstimate:
    """A sample mean of discounted returns and its standard error ``std / sqrt(num_states)``."""

    mean: float
    std_error: float
    num_states: int


class _StationaryPolicy(torch.nn.Module):
    """``a = pi(s)`` for a :class:`PiecewiseConstant` ``pi``; ``observation [*B, d] -> [*B]``."""

    def __init__(self, policy: PiecewiseConstant) -> None:
        super().__init__()
        self.policy = policy

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return self.policy(observation[..., 0])


class _PerStepPolicy(torch.nn.Module):
    """``a = pi_t(s)`` for one :class:`PiecewiseConstant` per step, ``t`` read from ``step_count``.

    Each map is evaluated on the states at its step only (a loop over the ``T`` maps, not over
    states), with the exact lookup of :meth:`PiecewiseConstant.__call__`. Gathering a padded
    table of breaks per element instead would cost ``N * P`` memory (``P`` ~ 1200 pieces for
    SEMI-RAND's first step).
    """

    def __init__(self, policies: Sequence[PiecewiseConstant]) -> None:
        super().__init__()
        self.policies = tuple(policies)

    def forward(self, observation: torch.Tensor, step_count: torch.Tensor) -> torch.Tensor:
        state, step = observation[..., 0], step_count[..., 0]
        action = torch.zeros(step.shape, dtype=torch.int64, device=observation.device)
        for t, policy in enumerate(self.policies):
            at_step = step == t
            if at_step.any():
                action[at_step] = policy(state[at_step])
        return action


class _CallablePolicy(torch.nn.Module):
    """A plain callable ``observation [N, d] -> actions [N]`` (or ``[N, 1]``) as a module."""

    def __init__(self, function: Callable[[torch.Tensor], Any]) -> None:
        super().__init__()
        self.function = function

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        action = torch.as_tensor(self.function(observation), device=observation.device)
        if action.shape == (*observation.shape[:-1], 1):
            action = action.squeeze(-1)
        return action


def _as_policy_module(policy: PolicyLike, horizon: int) -> TensorDictModuleBase:
    """Wrap every accepted policy form into a TensorDict module writing ``"action"``."""
    from tensordict.nn import TensorDictModule, TensorDictModuleBase
    from torchrl.envs.utils import RandomPolicy

    if isinstance(policy, (TensorDictModuleBase, RandomPolicy)):  # TensorDict in, TensorDict out
        return policy
    if isinstance(policy, PiecewiseConstant):
        return TensorDictModule(_StationaryPolicy(policy), [OBSERVATION], [ACTION])
    if isinstance(policy, (list, tuple)) and all(isinstance(p, PiecewiseConstant) for p in policy):
        if len(policy) != horizon:
            raise ValueError(
                f"a per-step policy needs one PiecewiseConstant per step: horizon {horizon}, "
                f"got {len(policy)}"
            )
        return TensorDictModule(_PerStepPolicy(policy), [OBSERVATION, STEP_COUNT], [ACTION])
    if callable(policy):
        return TensorDictModule(_CallablePolicy(policy), [OBSERVATION], [ACTION])
    raise TypeError(
        "policy must be a TensorDictModule (reading 'observation', writing 'action'), a "
        "PiecewiseConstant, a sequence of horizon PiecewiseConstant (one per step) or a "
        f"callable observation -> action; got {type(policy).__name__}"
    )


def monte_carlo_return(
    mdp: PiecewiseLinearMDP,
    policy: PolicyLike,
    num_states: int = 100_000,
    seed: int = 0,
    dtype: torch.dtype = torch.float64,
    time_feature: bool = False,
    gamma: float | None = None,
) -> MonteCarloEstimate:
    """Estimate ``eta(pi) = E_{s ~ U(0,1)} sum_{t < T} gamma^t r(s_t, a_t)`` (`sec:preliminary`).

    Runs ``num_states`` start states ``s ~ U(0, 1)`` in one batched env for ``T = mdp.horizon``
    steps (``env.rollout(T, policy, break_when_any_done=False)``) and averages the discounted
    returns. Accepted ``policy`` forms:

    - a TensorDict module (``TensorDictModuleBase``, e.g. a TorchRL actor, or TorchRL's
      ``RandomPolicy``, whose actions are drawn for the batch of starts) reading
      ``"observation"`` (``[N, 1]``, or ``[N, 2]`` with ``time_feature``) and possibly
      ``"step_count"`` (``[N, 1]``), writing ``"action"`` (``[N]``, ``[N, 1]`` or bool one-hot);
    - a :class:`PiecewiseConstant` (stationary): ``a = policy(observation[..., 0])``;
    - a list/tuple of ``T`` :class:`PiecewiseConstant` (non-stationary, e.g.
      ``solve(mdp).policies``): step ``t`` (read from ``"step_count"``) uses ``policy[t]``;
    - any other callable mapping the observation tensor ``[N, d]`` to actions ``[N]``/``[N, 1]``.

    Args:
        mdp: the MDP.
        policy: the policy, in one of the forms above.
        num_states: number of start states (the batch size), >= 2.
        seed: seed of the env's start-state generator.
        dtype: float dtype of states and rewards (float64 keeps policy kinks exact).
        time_feature: append ``t / horizon`` to the observation.
        gamma: discount; defaults to ``mdp.gamma``.

    Returns:
        The sample mean, its standard error and ``num_states``.
    """
    from torchrl.envs.utils import RandomPolicy

    from boots_trl.envs.piecewise_env import PiecewiseLinearMDPEnv

    if isinstance(num_states, bool) or not isinstance(num_states, int) or num_states < 2:
        raise ValueError(f"num_states must be an int >= 2, got {num_states!r}")
    gamma = mdp.gamma if gamma is None else float(gamma)
    if not 0.0 < gamma <= 1.0:
        raise ValueError(f"gamma must be in (0, 1], got {gamma}")
    module = _as_policy_module(policy, mdp.horizon)
    env = PiecewiseLinearMDPEnv(
        mdp, [num_states], time_feature=time_feature, dtype=dtype, seed=seed
    )
    if isinstance(module, RandomPolicy):  # uniform actions, drawn for this batch of starts
        module = RandomPolicy(env.full_action_spec)
    with torch.no_grad():
        rollout = env.rollout(
            mdp.horizon, policy=module, auto_reset=True, break_when_any_done=False
        )
    rewards = rollout.get((NEXT, REWARD))[..., 0]  # [N, T]
    discounts = gamma ** torch.arange(rewards.shape[-1], dtype=rewards.dtype)
    returns = (rewards * discounts).sum(-1)
    return MonteCarloEstimate(
        mean=float(returns.mean()),
        std_error=float(returns.std(unbiased=True) / math.sqrt(num_states)),
        num_states=num_states,
    )
