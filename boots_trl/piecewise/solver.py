"""Exact finite-horizon Bellman backups for 1-D piecewise-linear MDPs (`sec:random_mdp`).

``Q_h(s, a) = r(s, a) + gamma * V_{h+1}(f(s, a))`` and ``V_h = max_a Q_h(., a)`` with
``V_T = 0``, computed on exact piecewise-linear functions: compose with the dynamics, add the
reward, take the pointwise maximum (`sec:random_mdp`, "we iteratively apply the Bellman
operator to update the kinks and their values").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from boots_trl.piecewise.functions import (
    PiecewiseConstant,
    PiecewiseLinear,
    pointwise_max,
    select_by_policy,
)


class PiecewiseLinearMDPLike(Protocol):
    """What the solver reads from an MDP (see :class:`boots_trl.envs.PiecewiseLinearMDP`)."""

    dynamics_functions: tuple[PiecewiseLinear, ...]
    reward_functions: tuple[PiecewiseLinear, ...]
    horizon: int
    gamma: float


@dataclass(frozen=True)
class StageSolution:
    """The optimal Q, V and policy of one decision step, with ``steps_to_go`` steps remaining."""

    q: tuple[PiecewiseLinear, ...]
    v: PiecewiseLinear
    policy: PiecewiseConstant
    steps_to_go: int

    @property
    def num_policy_pieces(self) -> int:
        """Number of maximal intervals on which the optimal action is constant."""
        return self.policy.num_pieces

    @property
    def num_q_pieces(self) -> tuple[int, ...]:
        """Pieces of ``Q(., a)`` per action, counted the paper's way."""
        return tuple(q.num_pieces for q in self.q)


@dataclass(frozen=True)
class ExactSolution:
    """Exact solution of a finite-horizon piecewise-linear MDP; attributes describe step 0."""

    stages: tuple[StageSolution, ...]
    gamma: float

    @property
    def horizon(self) -> int:
        """Number of decision steps solved."""
        return len(self.stages)

    def stage(self, h: int) -> StageSolution:
        """The solution at decision step ``h`` (``horizon - h`` steps to go)."""
        if not 0 <= h < self.horizon:
            raise ValueError(f"stage h must be in [0, {self.horizon - 1}], got {h}")
        return self.stages[h]

    @property
    def q(self) -> tuple[PiecewiseLinear, ...]:
        """``Q*_0(., a)`` per action."""
        return self.stages[0].q

    @property
    def v(self) -> PiecewiseLinear:
        """``V*_0``."""
        return self.stages[0].v

    @property
    def policy(self) -> PiecewiseConstant:
        """``pi*_0`` (ties broken towards the lowest action)."""
        return self.stages[0].policy

    @property
    def num_policy_pieces(self) -> int:
        """Pieces of ``pi*_0``."""
        return self.stages[0].num_policy_pieces

    @property
    def optimal_return(self) -> float:
        """``eta* = E_{s ~ U(0,1)} V*_0(s)`` (`sec:preliminary`), exact."""
        return self.stages[0].v.integral()

    @property
    def policies(self) -> tuple[PiecewiseConstant, ...]:
        """The optimal non-stationary policy, one piecewise-constant map per step."""
        return tuple(stage.policy for stage in self.stages)


def bellman_backup(
    mdp: PiecewiseLinearMDPLike, v_next: PiecewiseLinear
) -> tuple[tuple[PiecewiseLinear, ...], PiecewiseLinear, PiecewiseConstant]:
    """One exact backup (`equ:bellman_equation`): ``Q = r + gamma V(f(s, a))``, ``V = max_a Q``."""
    q = tuple(
        reward + mdp.gamma * v_next.compose(dynamics)
        for dynamics, reward in zip(mdp.dynamics_functions, mdp.reward_functions, strict=True)
    )
    v, policy = pointwise_max(q)
    return q, v, policy


def _check_horizon(mdp: PiecewiseLinearMDPLike, horizon: int | None) -> int:
    horizon = mdp.horizon if horizon is None else horizon
    if isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 1:
        raise ValueError(f"horizon must be a positive int, got {horizon!r}")
    return horizon


def solve(mdp: PiecewiseLinearMDPLike, horizon: int | None = None) -> ExactSolution:
    """Solve ``mdp`` exactly by ``horizon`` (default ``mdp.horizon``) backups from ``V_T = 0``."""
    horizon = _check_horizon(mdp, horizon)
    v = PiecewiseLinear.constant(0.0)
    stages: list[StageSolution] = []
    for steps_to_go in range(1, horizon + 1):  # the loop over the horizon is inherent
        q, v, policy = bellman_backup(mdp, v)
        stages.append(StageSolution(q, v, policy, steps_to_go))
    return ExactSolution(tuple(reversed(stages)), mdp.gamma)


def policy_value(
    mdp: PiecewiseLinearMDPLike,
    policy: PiecewiseConstant | Sequence[PiecewiseConstant],
    horizon: int | None = None,
) -> PiecewiseLinear:
    """Exact ``V^pi_0`` of a piecewise-constant policy (`equ:bellman_equation`, the pi-part).

    ``policy`` is one stationary map, or one map per step (length ``horizon``).
    """
    horizon = _check_horizon(mdp, horizon)
    if isinstance(policy, PiecewiseConstant):
        per_step: Sequence[PiecewiseConstant] = [policy] * horizon
    else:
        per_step = list(policy)
        if len(per_step) != horizon:
            raise ValueError(
                f"a non-stationary policy needs one map per step: horizon {horizon}, got "
                f"{len(per_step)} maps"
            )
        for h, step_policy in enumerate(per_step):
            if not isinstance(step_policy, PiecewiseConstant):
                raise TypeError(
                    f"policy[{h}] must be a PiecewiseConstant, got {type(step_policy).__name__}"
                )
    v = PiecewiseLinear.constant(0.0)
    for step_policy in reversed(per_step):
        reward_pi = select_by_policy(step_policy, mdp.reward_functions)
        dynamics_pi = select_by_policy(step_policy, mdp.dynamics_functions)
        v = reward_pi + mdp.gamma * v.compose(dynamics_pi)
    return v


def evaluate_policy(
    mdp: PiecewiseLinearMDPLike,
    policy: PiecewiseConstant | Sequence[PiecewiseConstant],
    horizon: int | None = None,
) -> float:
    """Exact return ``eta(pi) = E_{s ~ U(0,1)} V^pi(s)`` of a piecewise-constant policy."""
    return policy_value(mdp, policy, horizon).integral()
