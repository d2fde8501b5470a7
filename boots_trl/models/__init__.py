"""Learned dynamics models."""

from __future__ import annotations

from boots_trl.models.toy import ToyDynamicsModel, fit_dynamics

__all__ = ["ToyDynamicsModel", "fit_dynamics"]
