"""Exact piecewise-linear functions and Bellman backups for the paper's 1-D MDPs."""

from __future__ import annotations

from boots_trl.piecewise.functions import (
    PiecewiseConstant,
    PiecewiseLinear,
    compose,
    pointwise_max,
    select_by_policy,
)
from boots_trl.piecewise.optimal_q import OptimalQValue, optimal_q_module
from boots_trl.piecewise.relu import from_relu_mlp, greedy_policy_pieces
from boots_trl.piecewise.solver import (
    ExactSolution,
    StageSolution,
    bellman_backup,
    evaluate_policy,
    policy_value,
    solve,
)

__all__ = [
    "ExactSolution",
    "OptimalQValue",
    "PiecewiseConstant",
    "PiecewiseLinear",
    "StageSolution",
    "bellman_backup",
    "compose",
    "evaluate_policy",
    "from_relu_mlp",
    "greedy_policy_pieces",
    "optimal_q_module",
    "pointwise_max",
    "policy_value",
    "select_by_policy",
    "solve",
]
