"""BOOTS planners (`alg:boots`): k-step model bootstrapping of any Q-value agent."""

from __future__ import annotations

from boots_trl.lazy import lazy_exports

_EXPORTS = {
    "BootsPlanner": "boots",
    "CallableTransition": "transition",
    "CEMConfig": "config",
    "functional": "functional",
    "ModelEnvTransition": "transition",
    "PlannerConfig": "config",
    "reparametrise": "functional",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = sorted(_EXPORTS)
