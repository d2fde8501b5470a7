"""BOOTS planners (`alg:boots`): k-step model bootstrapping of any Q-value agent."""

from __future__ import annotations

from boots_trl.planners import functional
from boots_trl.planners.boots import BootsPlanner, CEMConfig, reparametrise

__all__ = ["BootsPlanner", "CEMConfig", "functional", "reparametrise"]
