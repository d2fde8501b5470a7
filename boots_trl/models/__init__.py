"""Dynamics models sharing one interface (:class:`~boots_trl.models.base.WorldModel`)."""

from __future__ import annotations

from boots_trl.lazy import lazy_exports

_EXPORTS = {
    "DeltaMLPDynamics": "dynamics",
    "DynamicsConfig": "config",
    "EnsembleLinear": "ensemble",
    "EnsemblePredictionView": "ensemble",
    "fit_dynamics": "toy",
    "fit_dynamics_model": "dynamics",
    "fit_gaussian_ensemble": "ensemble",
    "fit_with_config": "dynamics",
    "FixupBlock": "fixup",
    "FixupDynamics": "fixup",
    "FixupNet": "fixup",
    "GaussianEnsembleDynamics": "ensemble",
    "make_dynamics_model": "dynamics",
    "make_model_optimizer": "dynamics",
    "normalized_delta_loss": "dynamics",
    "NormalizedDeltaDynamics": "base",
    "open_loop_errors": "dynamics",
    "RunningNormalizer": "base",
    "ToyDynamicsModel": "toy",
    "WorldModel": "base",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = sorted(_EXPORTS)
