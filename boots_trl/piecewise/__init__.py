"""Exact piecewise-linear functions and Bellman backups for the paper's 1-D MDPs."""

from __future__ import annotations

from boots_trl.piecewise.functions import (
    PiecewiseConstant,
    PiecewiseLinear,
    compose,
    pointwise_max,
    select_by_policy,
)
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
    "PiecewiseConstant",
    "PiecewiseLinear",
    "StageSolution",
    "bellman_backup",
    "compose",
    "evaluate_policy",
    "pointwise_max",
    "policy_value",
    "select_by_policy",
    "solve",
]
