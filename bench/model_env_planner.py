"""BOOTS through a model env (``BootsPlanner.from_model_env``) vs the same model passed directly.

BOOTS-SAC's planner (CEM over the policy noise, 500 candidates, 5 iterations, 50 elites,
horizon 4, twin SAC critics) on HalfCheetah shapes (obs 18, act 6) with the default 4 x 200
``DeltaMLPDynamics``: ``from_env(env, model, reward_fn, qvalues, ...)`` next to
``from_model_env(LearnedModelEnv(model, reward_fn, None, ...), qvalues, ...)``. Both must give
the same actions; the script checks that, then prints the median ms per planning call over
interleaved calls (A, B, A, B, ...) at 1 and 8 root states.

Usage: ``python bench/model_env_planner.py [--threads 1] [--calls 20]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import torch
from tensordict import TensorDict

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe_machine, run_in_temp_dir  # noqa: E402

from boots_trl.agents import SACConfig, make_sac  # noqa: E402
from boots_trl.envs import LearnedModelEnv, make_mujoco_env, reward_fn  # noqa: E402
from boots_trl.models import DeltaMLPDynamics  # noqa: E402
from boots_trl.planners import BootsPlanner, CEMConfig  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--calls", type=int, default=20)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(describe_machine())
    torch.manual_seed(0)
    env = make_mujoco_env("HalfCheetah", sim_state=False)
    agent = make_sac(env, SACConfig())
    model = DeltaMLPDynamics(18, 6).eval()
    reward = reward_fn("HalfCheetah")
    model_env = LearnedModelEnv(model, reward, None, env.full_action_spec["action"], 18)
    common = dict(
        policy=agent.actor,
        horizon=4,
        gamma=0.99,
        method="cem_noise",
        cem=CEMConfig(num_candidates=500, num_iterations=5, num_elites=50, keep_elites=0),
        seed=0,
        compile=False,  # eager, so the two paths' own overheads show
    )
    direct = BootsPlanner.from_env(env, model, reward, agent.qvalues, **common)
    through_env = BootsPlanner.from_model_env(model_env, agent.qvalues, **common)
    for num_roots in (1, 8):
        obs = env.rollout(num_roots, break_when_any_done=False)["observation"]
        td = TensorDict({"observation": obs}, [num_roots])
        same = torch.equal(direct(td.clone())["action"], through_env(td.clone())["action"])
        times: dict[str, list[float]] = {"from_env": [], "from_model_env": []}
        calls = args.calls if num_roots == 1 else max(3, args.calls // 4)
        for _ in range(calls):
            for name, planner in (("from_env", direct), ("from_model_env", through_env)):
                planner.reset()
                start = time.perf_counter()
                planner(td.clone())
                times[name].append(1e3 * (time.perf_counter() - start))
        a, b = (statistics.median(times[k]) for k in ("from_env", "from_model_env"))
        print(
            f"{num_roots} root(s): from_env {a:7.2f} ms, from_model_env {b:7.2f} ms "
            f"({100 * (b / a - 1):+.1f}%), identical actions: {same}, {calls} calls each"
        )


if __name__ == "__main__":
    run_in_temp_dir(main)
