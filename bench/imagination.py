"""MBSAC's imagined batch: a hand-written step loop vs TorchRL's ``model_env.rollout``.

Default MBSAC shapes (`alg:mbsac`): 64 replay start states rolled 3 steps through the
authors' Fixup 200 x 2 model (``LearnedModelEnv``, HalfCheetah obs 18 / act 6) with the
default SAC actor (256 x 256) sampling actions. Both give the same transitions (checked
here on the same seed); the script prints the median ms per imagined batch over interleaved
calls (loop, rollout, loop, ...). ``boots_trl.agents.mbsac.imagine`` uses the rollout.

Usage: ``python bench/imagination.py [--threads 1] [--calls 50]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import ExplorationType, set_exploration_type
from torchrl.envs.utils import step_mdp

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe_machine, run_in_temp_dir  # noqa: E402

from boots_trl import keys  # noqa: E402
from boots_trl.agents import SACConfig, imagine, make_sac  # noqa: E402
from boots_trl.agents.mbsac import SAC_KEYS  # noqa: E402
from boots_trl.envs import LearnedModelEnv, make_mujoco_env, reward_fn  # noqa: E402
from boots_trl.models import FixupDynamics  # noqa: E402


@torch.no_grad()
def imagine_loop(model_env, policy, start_observation: torch.Tensor, length: int) -> TensorDictBase:
    """The hand-written loop MBSAC used before (step, select, step_mdp; drop after done)."""
    start = TensorDict({keys.OBSERVATION: start_observation}, [start_observation.shape[0]])
    td = model_env.reset(start)
    steps = []
    with set_exploration_type(ExplorationType.RANDOM):
        for _ in range(length):
            td = model_env.step(policy(td))
            steps.append(td.select(*SAC_KEYS))
            td = step_mdp(td, exclude_action=True)
    rollout = torch.stack(steps, dim=1)
    done = rollout.get((keys.NEXT, keys.DONE)).squeeze(-1)
    alive = torch.ones_like(done)
    alive[:, 1:] = ~done[:, :-1].cumsum(1).bool()
    return rollout[alive]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--calls", type=int, default=50)
    parser.add_argument("--starts", type=int, default=64)
    parser.add_argument("--length", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(describe_machine())
    torch.manual_seed(0)
    env = make_mujoco_env("HalfCheetah", sim_state=False)
    agent = make_sac(env, SACConfig())
    model = FixupDynamics(18, 6, units=200, num_blocks=2).eval()
    model_env = LearnedModelEnv(
        model, reward_fn("HalfCheetah"), None, env.full_action_spec["action"], 18
    )
    starts = torch.randn(args.starts, 18)
    torch.manual_seed(1)
    a = imagine_loop(model_env, agent.actor, starts, args.length)
    torch.manual_seed(1)
    b = imagine(model_env, agent.actor, starts, args.length)
    same = all(torch.equal(a.get(k), b.get(k)) for k in SAC_KEYS)
    times: dict[str, list[float]] = {"loop": [], "rollout": []}
    for _ in range(args.calls):
        for name, fn in (("loop", imagine_loop), ("rollout", imagine)):
            start = time.perf_counter()
            fn(model_env, agent.actor, starts, args.length)
            times[name].append(1e3 * (time.perf_counter() - start))
    loop, rollout = statistics.median(times["loop"]), statistics.median(times["rollout"])
    print(
        f"{args.starts} starts x {args.length} steps: loop {loop:.2f} ms, rollout {rollout:.2f} ms "
        f"({100 * (rollout / loop - 1):+.1f}%), identical transitions: {same}, "
        f"median of {args.calls} interleaved calls"
    )


if __name__ == "__main__":
    run_in_temp_dir(main)
