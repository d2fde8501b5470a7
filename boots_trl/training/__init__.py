"""Training: the online MuJoCo trainer and the loop pieces the toy agents share.

- the online trainer (:mod:`~boots_trl.training.online`, :mod:`~boots_trl.training.algorithms`,
  :mod:`~boots_trl.training.boots_eval`, :mod:`~boots_trl.training.run_dir`): ``train``,
  ``load_run``, the configs; loaded on first use (they import the agents, which import the
  loop pieces below);
- the toy loop pieces: collection, replay, gradient steps, imagination, evaluation.
"""

from __future__ import annotations

import importlib

from boots_trl.training.evaluation import NormalizedReturn, evaluate_return
from boots_trl.training.imagination import imagine_rollouts
from boots_trl.training.loop import (
    CollectionStats,
    collect_and_train,
    gradient_step,
    horizon_as_terminal,
    make_replay_buffer,
    quiet_torchrl,
)

_LAZY = {
    "ALGORITHMS": "algorithms",
    "Algorithm": "algorithms",
    "train": "algorithms",
    "sac_update": "algorithms",
    "make_mbsac_update": "algorithms",
    "OnlineRun": "run",
    "OnlineTrainer": "online",
    "build_run": "online",
    "EvalConfig": "config",
    "SacBootsConfig": "config",
    "MbsacBootsConfig": "config",
    "MbpoBootsConfig": "config",
    "validate_mbpo_boots": "config",
    "validate_sac_boots": "config",
    "validate_mbsac_boots": "config",
    "load_run": "algorithms",
    "read_config": "algorithms",
    "make_boots_planner": "boots_eval",
    "Variant": "paired",
    "paired_episodes": "paired",
    "start_seeds": "paired",
    "summarise_paired": "paired",
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f"boots_trl.training.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'boots_trl.training' has no attribute {name!r}")


__all__ = [
    *_LAZY,
    "CollectionStats",
    "NormalizedReturn",
    "collect_and_train",
    "evaluate_return",
    "gradient_step",
    "horizon_as_terminal",
    "imagine_rollouts",
    "make_replay_buffer",
    "quiet_torchrl",
]
