"""Dynamics models sharing one interface (:class:`~boots_trl.models.base.WorldModel`)."""

from __future__ import annotations

from boots_trl.models.base import NormalizedDeltaDynamics, RunningNormalizer, WorldModel
from boots_trl.models.dynamics import (
    DeltaMLPDynamics,
    DynamicsConfig,
    fit_dynamics_model,
    fit_with_config,
    make_dynamics_model,
    make_model_optimizer,
    normalized_delta_loss,
    open_loop_errors,
)
from boots_trl.models.ensemble import (
    EnsembleLinear,
    EnsemblePredictionView,
    GaussianEnsembleDynamics,
    fit_gaussian_ensemble,
)
from boots_trl.models.fixup import FixupBlock, FixupDynamics, FixupNet
from boots_trl.models.toy import ToyDynamicsModel, fit_dynamics

__all__ = [
    "DeltaMLPDynamics",
    "DynamicsConfig",
    "EnsembleLinear",
    "EnsemblePredictionView",
    "FixupBlock",
    "GaussianEnsembleDynamics",
    "fit_gaussian_ensemble",
    "FixupDynamics",
    "FixupNet",
    "NormalizedDeltaDynamics",
    "RunningNormalizer",
    "ToyDynamicsModel",
    "WorldModel",
    "fit_dynamics",
    "fit_dynamics_model",
    "fit_with_config",
    "make_dynamics_model",
    "make_model_optimizer",
    "normalized_delta_loss",
    "open_loop_errors",
]
