"""Plan quality of CEM with and without kept elites (`CEMConfig.keep_elites`).

Two paired checks, every variant from the same start states and planner seed:

- ``pendulum``: the true ``Pendulum-v1`` dynamics (the torch pendulum of
  ``tests/planners/pendulum.py``, checked against gymnasium in ``tests/planners/test_boots.py``),
  ``method="cem_action"``, k = 25, 500 x 10, Q = 0, 200 real steps from five start states: the
  return of each.
- ``planned --run <run_dir>``: BOOTS as the run's recipe configures it (its learned model,
  its SAC critics at the leaves) planning from ``--states`` states of the run's replay
  buffer: `equ:boots-q`'s planned value, the objective CEM maximises, paired per state.

Usage: ``python bench/kept_elites.py pendulum [--keep 0 50]`` or
``python bench/kept_elites.py planned --run outputs/HalfCheetah__sac_boots__s0 [--keep 0 50]
[--states 256]``.
Returns on saved runs come from ``recipes/boots_ablation.py planner.cem.keep_elites=...`` instead.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

import torch
from tensordict import TensorDict

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(ROOT))  # the test helpers: tests.planners.pendulum

from machine import describe_machine  # noqa: E402

from boots_trl import keys  # noqa: E402
from boots_trl.planners import CEMConfig  # noqa: E402

# the start states of docs/planner.md's warm-start comparison: (theta, theta_dot)
PENDULUM_STARTS = [(math.pi, 0.0), (math.pi - 0.3, 0.5), (-2.5, -1.0), (2.0, 4.0), (math.pi, -0.1)]


def kept_elites_pendulum_return(keep: int, start: tuple[float, float]) -> float:
    """The pendulum return from ``start`` with ``keep_elites=keep`` (500 x 10, 50 elites)."""
    from tests.planners.pendulum import pendulum_return

    cem = CEMConfig(num_candidates=500, num_iterations=10, num_elites=50, keep_elites=keep)
    return pendulum_return(cem, start)


def planned_values(run_dir: str, keeps: list[int], states: int) -> dict[int, torch.Tensor]:
    """Planned value ``[states]`` per ``keep_elites``, from the same replay states."""
    from boots_trl.training.algorithms import load_run
    from boots_trl.training.boots_eval import make_boots_planner

    run = load_run(run_dir)
    run.model.eval()
    torch.manual_seed(0)
    obs = run.buffer.sample(states)[keys.OBSERVATION]
    steps = torch.zeros(states, 1, dtype=torch.long)  # each state starts its own plan
    values = {}
    for keep in keeps:
        planner = run.cfg.eval.planner.with_overrides(cem={"keep_elites": keep})
        eval_cfg = dataclasses.replace(run.cfg.eval, planner=planner)
        planner = make_boots_planner(
            run.env_name, run.eval_env, run.agent, run.model, eval_cfg, run.cfg.sac.gamma, 0
        )
        td = TensorDict({keys.OBSERVATION: obs, keys.STEP_COUNT: steps}, [states])
        tic = time.perf_counter()
        values[keep] = planner(td)["boots", "value"].squeeze(-1)
        print(
            f"keep_elites={keep}: mean planned value {values[keep].mean():.3f} "
            f"({time.perf_counter() - tic:.1f} s with compiling)",
            flush=True,
        )
    return values


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("check", choices=["pendulum", "planned"])
    parser.add_argument("--keep", type=int, nargs="+", default=[0, 50])
    parser.add_argument("--run", help="run directory (planned)")
    parser.add_argument("--states", type=int, default=256)
    args = parser.parse_args()
    if args.check == "planned" and not args.run:
        parser.error("planned needs --run <run_dir>")
    torch.set_num_threads(1)
    print(describe_machine())
    if args.check == "pendulum":
        for keep in args.keep:
            returns = [kept_elites_pendulum_return(keep, start) for start in PENDULUM_STARTS]
            listed = " / ".join(f"{r:.1f}" for r in returns)
            print(f"keep_elites={keep}: returns {listed} (mean {sum(returns) / len(returns):.1f})")
        return
    values = planned_values(args.run, args.keep, args.states)
    base = values[args.keep[0]]
    for keep in args.keep[1:]:
        diff = values[keep] - base
        print(
            f"keep_elites={keep} - keep_elites={args.keep[0]}: mean {diff.mean():+.4f} "
            f"({diff.mean() / base.abs().mean():+.2%}), higher at "
            f"{(diff > 0).float().mean():.0%} and lower at {(diff < 0).float().mean():.0%} "
            f"of {args.states} states"
        )


if __name__ == "__main__":
    main()  # the planner plans under no_grad itself; a run loads with grad mode on
