"""Every seed a run draws, named and derived from the run's one ``seed`` (one place).

The streams stay apart so that adding an evaluation never changes training: training
resets from ``seed + frames``, evaluation episodes from ``seed + 10_000 + j``, a toy run's
evaluations fork the torch RNG at ``seed + 20_000 + step``. :func:`seed_globals` seeds the
global generators that a checkpoint saves (torch, numpy, Python's ``random``), so the same
command gives the same bits, checkpoint RNG state included.
"""

from __future__ import annotations

import random

import numpy as np

EVAL_START_OFFSET = 10_000  # evaluation starts: run_seed + 10_000 + j
TOY_EVAL_OFFSET = 20_000  # a toy run's evaluation stream: run_seed + 20_000 + step


def seed_globals(seed: int) -> None:
    """Seed torch's, numpy's and Python's global generators (what ``GlobalRNGState`` saves)."""
    import torch

    torch.manual_seed(seed)
    np.random.seed(seed % 2**32)
    random.seed(seed)


def train_env_seed(run_seed: int, frames: int) -> int:
    """The training env's reset seed when a run starts (or resumes) at ``frames`` env steps."""
    return run_seed + frames


def eval_start_seeds(run_seed: int, episodes: int) -> list[int]:
    """The reset seeds of a run's ``episodes`` evaluation episodes (the same for every variant,
    and the planner's seed for that episode)."""
    return [run_seed + EVAL_START_OFFSET + j for j in range(episodes)]


def eval_env_seed(run_seed: int) -> int:
    """The evaluation env's seed before its first episode (each episode then reseeds it)."""
    return run_seed + EVAL_START_OFFSET


def toy_eval_seed(run_seed: int, step: int) -> int:
    """The torch seed of a toy run's evaluation at ``step`` (forked: training is unaffected)."""
    return run_seed + TOY_EVAL_OFFSET + step
