"""BOOTS planners (`alg:boots`): k-step model bootstrapping of any Q-value agent."""

from __future__ import annotations

from boots_trl.planners import functional
from boots_trl.planners.boots import BootsPlanner, reparametrise
from boots_trl.planners.config import CEMConfig, PlannerSettings
from boots_trl.planners.transition import ModelEnvTransition

__all__ = [
    "BootsPlanner",
    "CEMConfig",
    "ModelEnvTransition",
    "PlannerSettings",
    "functional",
    "reparametrise",
]
