"""Shared loop pieces of the recipes: collection, replay, evaluation."""

from __future__ import annotations

from boots_trl.training.evaluation import NormalisedReturn, evaluate_return
from boots_trl.training.loop import (
    CollectionStats,
    collect_and_train,
    horizon_as_terminal,
    make_replay_buffer,
)

__all__ = [
    "CollectionStats",
    "NormalisedReturn",
    "collect_and_train",
    "evaluate_return",
    "horizon_as_terminal",
    "make_replay_buffer",
]
