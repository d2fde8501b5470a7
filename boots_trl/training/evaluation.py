"""Evaluation of a policy on the toy MDP: return from U(0, 1) starts / exact optimum."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import torch

from boots_trl.envs.monte_carlo import monte_carlo_return


@dataclass(frozen=True)
class NormalizedReturn:
    """Monte-Carlo return ``eta(pi)``, its s.e. and ``eta(pi) / eta*`` (`fig:random-MDP`)."""

    mean: float
    std_error: float
    normalized: float
    num_states: int


def evaluate_return(
    mdp,
    policy: Any,
    optimal_return: float,
    num_states: int = 10_000,
    chunk_size: int | None = None,
    seed: int = 0,
    dtype: torch.dtype = torch.float32,
    time_feature: bool = False,
) -> NormalizedReturn:
    """``eta(pi) = E_{s ~ U(0,1)} sum_t gamma^t r_t`` over ``num_states`` starts, in chunks.

    Chunks (independent start states, seeds ``seed, seed + 1, ...``) bound the memory of
    exhaustive planners; their means are pooled with equal weights.
    """
    if optimal_return <= 0:
        raise ValueError(f"optimal_return must be > 0 to normalize, got {optimal_return}")
    chunk_size = num_states if chunk_size is None else min(chunk_size, num_states)
    if chunk_size < 2:
        raise ValueError(f"chunk_size must be >= 2, got {chunk_size}")
    num_chunks = max(1, num_states // chunk_size)
    estimates = [
        monte_carlo_return(
            mdp, policy, chunk_size, seed=seed + i, dtype=dtype, time_feature=time_feature
        )
        for i in range(num_chunks)
    ]
    mean = sum(e.mean for e in estimates) / num_chunks
    std_error = math.sqrt(sum(e.std_error**2 for e in estimates)) / num_chunks
    return NormalizedReturn(mean, std_error, mean / optimal_return, chunk_size * num_chunks)
