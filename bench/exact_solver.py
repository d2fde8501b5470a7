"""Time the exact solver on 1000 SEMI-RAND MDPs at H = 10 (target: <= 60 s on 2 cores).

    python bench/exact_solver.py                 # 1000 MDPs, 2 worker processes
    python bench/exact_solver.py --num-mdps 200 --workers 1

Prints the machine, wall seconds, MDPs per second and peak resident memory (the parent and
the largest worker), plus the distribution of per-MDP solve times.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe_machine  # noqa: E402

from boots_trl.envs.generated import solve_generated, solve_many  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-mdps", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--kind", default="semi_rand", choices=["rand", "semi_rand"])
    parser.add_argument("--horizon", type=int, default=10)
    args = parser.parse_args()
    print(describe_machine())
    solve_generated((args.kind, 10**6, args.horizon, 1.0))  # warm up numpy before timing
    start = time.perf_counter()
    results = list(solve_many(args.kind, range(args.num_mdps), args.horizon, workers=args.workers))
    seconds = time.perf_counter() - start
    per_mdp = np.array([r.solve_seconds for r in results])
    pieces = np.array([r.policy_pieces for r in results])
    parent_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    worker_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(
        f"exact solver: {args.num_mdps} {args.kind} MDPs, H={args.horizon}, "
        f"workers={args.workers}: "
        f"{seconds:.1f} s wall, {args.num_mdps / seconds:.1f} MDPs/s"
    )
    print(
        f"per-MDP solve time: median {np.median(per_mdp) * 1e3:.1f} ms, p99 "
        f"{np.quantile(per_mdp, 0.99) * 1e3:.1f} ms, max {per_mdp.max() * 1e3:.1f} ms; "
        f"policy pieces median {np.median(pieces):.0f}, max {pieces.max()}"
    )
    print(f"peak memory: parent {parent_mb:.0f} MiB, largest worker {worker_mb:.0f} MiB")
    print(f"target <= 60 s: {'met' if seconds <= 60 else 'MISSED'}")


if __name__ == "__main__":
    main()
