"""Solve many generated MDPs in parallel (`sec:random_mdp`, `app:random_generated_mdps`)."""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass

from boots_trl.piecewise.solver import solve

GENERATORS = ("rand", "semi_rand")


@dataclass(frozen=True)
class SolvedSummary:
    """Piece counts and optimal return of one generated MDP (first decision step)."""

    kind: str
    seed: int
    policy_pieces: int
    q_pieces: tuple[int, ...]
    v_pieces: int
    optimal_return: float
    solve_seconds: float

    def as_dict(self) -> dict:
        """Plain-JSON form."""
        return asdict(self)


def make_generated_mdp(kind: str, seed: int, horizon: int = 10, gamma: float = 1.0):
    """``rand_mdp`` or ``semi_rand_mdp`` by name (`sec:pseudo-random`)."""
    from boots_trl.envs.piecewise_mdp import rand_mdp, semi_rand_mdp

    makers: dict[str, Callable] = {"rand": rand_mdp, "semi_rand": semi_rand_mdp}
    if kind not in makers:
        raise ValueError(f"unknown MDP generator {kind!r}; valid: {sorted(makers)}")
    return makers[kind](seed, horizon=horizon, gamma=gamma)


def solve_generated(task: tuple[str, int, int, float]) -> SolvedSummary:
    """Generate and solve one MDP; ``task = (kind, seed, horizon, gamma)`` (picklable)."""
    kind, seed, horizon, gamma = task
    start = time.perf_counter()
    solution = solve(make_generated_mdp(kind, seed, horizon, gamma))
    return SolvedSummary(
        kind=kind,
        seed=seed,
        policy_pieces=solution.num_policy_pieces,
        q_pieces=solution.stage(0).num_q_pieces,
        v_pieces=solution.v.num_pieces,
        optimal_return=solution.optimal_return,
        solve_seconds=time.perf_counter() - start,
    )


def solve_many(
    kind: str, seeds: Sequence[int], horizon: int = 10, gamma: float = 1.0, workers: int = 2
) -> Iterator[SolvedSummary]:
    """Yield summaries of ``kind`` MDPs for ``seeds`` as they finish (order not guaranteed)."""
    if kind not in GENERATORS:
        raise ValueError(f"unknown MDP generator {kind!r}; valid: {list(GENERATORS)}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    tasks = [(kind, int(seed), horizon, gamma) for seed in seeds]
    if workers == 1:
        yield from map(solve_generated, tasks)
        return
    methods = multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context("fork" if "fork" in methods else None)
    with context.Pool(workers) as pool:
        yield from pool.imap_unordered(solve_generated, tasks, chunksize=8)
