"""Oracle transitions per second (`OracleDynamics`, issue 5) vs the plain env's steps per second.

For HalfCheetah-v5 and Humanoid-v5: the oracle at batch 1, 64 and 4096 states (from
``"sim_state"``, the exact path), next to raw gymnasium ``env.step`` and the TorchRL env
(``make_mujoco_env``: GymWrapper + DoubleToFloat + StepCounter + RewardSum) stepped by
``rollout``, all with random actions.

Usage: ``python bench/oracle.py [--threads 2] [--seconds 1.0] [--envs HalfCheetah Humanoid]``
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe_machine  # noqa: E402

from boots_trl.envs.mujoco_envs import (  # noqa: E402
    SIM_STATE,
    OracleDynamics,
    make_mujoco_env,
    make_planning_gym_env,
)
from boots_trl.keys import OBSERVATION  # noqa: E402


def _rate(fn, items_per_call: int, seconds: float) -> float:
    fn()  # warm up
    calls, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds or calls < 2:
        fn()
        calls += 1
    return calls * items_per_call / elapsed


def bench_env(name: str, threads: int, seconds: float) -> None:
    gym_env = make_planning_gym_env(name)
    gym_env.reset(seed=0)

    def gym_steps(n: int = 200) -> None:
        for _ in range(n):
            _, _, terminated, truncated, _ = gym_env.step(gym_env.action_space.sample())
            if terminated or truncated:
                gym_env.reset()

    env = make_mujoco_env(name)
    env.set_seed(0)
    print(f"{name}-v5: gymnasium env.step   {_rate(gym_steps, 200, seconds):9.0f} steps/s")
    rate = _rate(lambda: env.rollout(200, break_when_any_done=False), 200, seconds)
    print(f"{name}-v5: TorchRL env.rollout  {rate:9.0f} steps/s")
    pool = env.rollout(4096, break_when_any_done=False)  # states to start the oracle from
    oracle = OracleDynamics(name, num_threads=threads)
    for batch in (1, 64, 4096):
        obs, action, sim = (pool[k][:batch] for k in (OBSERVATION, "action", SIM_STATE))
        rate = _rate(lambda o=obs, a=action, s=sim: oracle(o, a, s), batch, seconds)
        print(f"{name}-v5: oracle batch {batch:5d}     {rate:9.0f} transitions/s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2, help="oracle threads")
    parser.add_argument("--seconds", type=float, default=1.0, help="time per measurement")
    parser.add_argument("--envs", nargs="+", default=["HalfCheetah", "Humanoid"])
    args = parser.parse_args()
    torch.set_num_threads(1)
    np.random.seed(0)
    print(describe_machine(), f"oracle_threads={args.threads}")
    os.chdir(tempfile.mkdtemp())  # MuJoCo writes MUJOCO_LOG.TXT into the working directory
    for name in args.envs:
        bench_env(name, args.threads, args.seconds)


if __name__ == "__main__":
    main()
