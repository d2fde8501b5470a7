"""Learned dynamics models."""

from __future__ import annotations

from boots_trl.models.dynamics import (
    DeltaMLPDynamics,
    DynamicsConfig,
    RunningNormalizer,
    fit_dynamics_model,
)
from boots_trl.models.toy import ToyDynamicsModel, fit_dynamics

__all__ = [
    "DeltaMLPDynamics",
    "DynamicsConfig",
    "RunningNormalizer",
    "ToyDynamicsModel",
    "fit_dynamics",
    "fit_dynamics_model",
]
