"""Shared loop pieces of the recipes: collection, replay, updates, imagination, evaluation."""

from __future__ import annotations

from boots_trl.training.evaluation import NormalisedReturn, evaluate_return
from boots_trl.training.imagination import imagine_rollouts
from boots_trl.training.loop import (
    CollectionStats,
    collect_and_train,
    gradient_step,
    horizon_as_terminal,
    make_replay_buffer,
)

__all__ = [
    "CollectionStats",
    "NormalisedReturn",
    "collect_and_train",
    "evaluate_return",
    "gradient_step",
    "horizon_as_terminal",
    "imagine_rollouts",
    "make_replay_buffer",
]
