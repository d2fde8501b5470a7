"""Planned actions per second of `BootsPlanner` vs TorchRL's `CEMPlanner`.

(a) exhaustive search on the toy MDP (`app:implement_toy`), k = 4 and 8, 1 and 4096 states;
(b) CEM in the policy's noise space with HalfCheetah- and Humanoid-sized networks (the
    authors' settings: 500 candidates, 5 iterations, 50 elites, k = 4), 1 and 64 states;
    BOOTS also with ``method="cem_action"`` (CEM over actions, CEMPlanner's search, plus the
    Q leaf; ``action_init="policy"``: started at the policy's imagined plan);
(c) TorchRL's `CEMPlanner` on the same model and population, printed as a ratio, and each
    planner's matmul floor (its matmuls alone, bias-free, timed on this machine).
Achieved FLOP rates (matmul FLOPs counted analytically, 2 * in * out per linear per sample)
are printed next to the machine's measured dense-matmul rate.

Usage: ``python bench/planner.py [--quick] [--threads N] [--device cpu|cuda]
[--autocast bfloat16] [--compile] [--keep-elites E] [--inductor-passes]
[--one-state-repeats R] [--one-state-only] [--skip-exhaustive]`` (``--compile``: BOOTS
with ``compile=True`` timed beside the eager one and ``CEMPlanner``, and ``BOOTS defaults``,
a planner built with no settings, as a user gets it; ``--inductor-passes``:
also compiled with the graph passes of ``bench/inductor_passes.py``; ``--keep-elites``: also
compiled ``cem_noise`` with ``CEMConfig(keep_elites=E)``, ``N - E`` new rollouts in the
iterations after the first; ``--autocast``: both
planners' matmuls in bf16, side by side; on CPUs with AMX, e.g. Sapphire Rapids, a bf16
matmul is ~8x a float32 one).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import random
import statistics
import time
from collections.abc import Callable

import torch
from tensordict import TensorDict
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import ModelBasedEnvBase
from torchrl.modules import MLP, CEMPlanner, ProbabilisticActor, QValueActor, TanhNormal

from boots_trl import keys
from boots_trl.envs import paper_semi_rand_mdp
from boots_trl.planners import BootsPlanner, CallableTransition, CEMConfig

# Network sizes from official-code.md: model width x (1 + 2 * Fixup blocks) hidden layers.
SIZES = {
    "HalfCheetah": dict(obs_dim=18, act_dim=6, model_cells=[200] * 5),
    "Humanoid": dict(obs_dim=377, act_dim=17, model_cells=[500] * 3),
}
HIDDEN = [256, 256]  # Q and policy
CEM = CEMConfig(num_candidates=500, num_iterations=5, num_elites=50, smoothing=0.5)
K = 4


def machine() -> str:
    cpu = platform.processor() or "unknown CPU"
    if os.path.exists("/proc/cpuinfo"):
        with open("/proc/cpuinfo") as f:
            names = [line.split(":", 1)[1].strip() for line in f if line.startswith("model name")]
        cpu = names[0] if names else cpu
    return (
        f"cpu: {cpu} | cores: {os.cpu_count()} | torch {torch.__version__} | "
        f"threads: {torch.get_num_threads()} | cuda: {torch.cuda.is_available()} | "
        f"load average: {os.getloadavg()[0]:.2f}"
    )


def timed(fn: Callable[[], object], repeats: int, device: torch.device) -> float:
    """Median wall seconds of ``fn`` over ``repeats`` calls, after one warm-up call."""
    fn()
    return statistics.median(_once(fn, device) for _ in range(repeats))


def timed_alternating(
    fns: list[Callable[[], object]], repeats: int, device: torch.device, warmup: bool = True
) -> list[list[float]]:
    """Wall seconds of each call of each of ``fns``, ``repeats`` rounds with the calls
    interleaved (a shuffled order per round) so all see the same load."""
    if warmup:
        for fn in fns:
            fn()
    times: list[list[float]] = [[] for _ in fns]
    order = random.Random(0)  # each round in a fresh order: no call always runs after another
    for _ in range(repeats):
        for i in order.sample(range(len(fns)), len(fns)):
            times[i].append(_once(fns[i], device))
    return times


def quartiles_ms(times: list[float]) -> str:
    """``" (IQR a-b ms)"``: the middle half of ``times`` (empty under 4 samples)."""
    if len(times) < 4:
        return ""
    low, _, high = statistics.quantiles(times, n=4)
    return f" (IQR {low * 1e3:.1f}-{high * 1e3:.1f} ms)"


def _once(fn, device: torch.device) -> float:
    if device.type == "cuda":
        torch.cuda.synchronize()
    start = time.perf_counter()
    fn()
    if device.type == "cuda":
        torch.cuda.synchronize()
    return time.perf_counter() - start


def matmul_rate(device: torch.device, size: int = 2048) -> float:
    """Measured dense float32 matmul FLOP/s (``size^3`` GEMM)."""
    a = torch.randn(size, size, device=device)
    b = torch.randn(size, size, device=device)
    seconds = timed(lambda: a @ b, 5, device)
    return 2 * size**3 / seconds


def matmul_chain_seconds(
    sizes: list[int], rows: int, device: torch.device, repeats: int = 20
) -> float:
    """Median seconds of the bias-free matmuls of an MLP ``[in, h1, ..., out]`` on ``rows``
    inputs: what its layers cost with no bias, activation, framework or Python around them."""
    weights = [torch.randn(i, o, device=device) for i, o in zip(sizes[:-1], sizes[1:], strict=True)]
    x = torch.randn(rows, sizes[0], device=device)

    def chain():
        y = x
        for w in weights:
            y = y @ w
        return y

    return timed(chain, repeats, device)


def linear_flops(sizes: list[int]) -> int:
    """Matmul FLOPs of one sample through an MLP with layer sizes ``[in, h1, ..., out]``."""
    return sum(2 * i * o for i, o in zip(sizes[:-1], sizes[1:], strict=True))


def mlp(in_dim: int, out_dim: int, cells: list[int]) -> nn.Module:
    return MLP(in_features=in_dim, out_features=out_dim, num_cells=cells, activation_class=nn.ReLU)


class Dynamics(nn.Module):
    """``s' = s + MLP([s, a])``: a learned-model stand-in of the authors' size."""

    def __init__(self, obs_dim: int, act_dim: int, cells: list[int]) -> None:
        super().__init__()
        self.net = mlp(obs_dim + act_dim, obs_dim, cells)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return obs + self.net(torch.cat([obs, action], -1))


def forward_reward(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor):
    """HalfCheetah-style (s, a, s') reward: forward velocity minus control cost."""
    return (next_obs[..., :1] - obs[..., :1]) / 0.05 - 0.1 * action.pow(2).sum(-1, keepdim=True)


class WorldModel(nn.Module):
    """Next observation and reward in one call, for TorchRL's model-based env."""

    def __init__(self, dynamics: Dynamics) -> None:
        super().__init__()
        self.dynamics = dynamics

    def forward(self, obs: torch.Tensor, action: torch.Tensor):
        next_obs = self.dynamics(obs, action)
        return next_obs, forward_reward(obs, action, next_obs)


class ModelEnv(ModelBasedEnvBase):
    """The same model as a TorchRL env (what `CEMPlanner` plans through)."""

    def __init__(self, dynamics: Dynamics, obs_dim: int, act_dim: int, device) -> None:
        world = TensorDictModule(
            WorldModel(dynamics),
            in_keys=[keys.OBSERVATION, keys.ACTION],
            out_keys=[keys.OBSERVATION, keys.REWARD],
        )
        super().__init__(world, device=device, batch_size=None)
        self.observation_spec = Composite(observation=Unbounded((obs_dim,), device=device))
        self.action_spec = Bounded(-1.0, 1.0, (act_dim,), device=device)
        self.reward_spec = Unbounded((1,), device=device)

    def _reset(self, tensordict=None, **kwargs):
        return TensorDict(self.observation_spec.zero(), batch_size=self.batch_size)


def bench_exhaustive(device, repeats: int, quick: bool) -> list[str]:
    mdp = paper_semi_rand_mdp()
    torch.manual_seed(0)
    net = mlp(1, 2, [64]).to(device)  # the paper's BOOTS-DQN Q width
    qvalue = QValueActor(net, in_keys=[keys.OBSERVATION], spec=Categorical(2))
    rows = []
    for k in (4, 8):
        planner = BootsPlanner(
            CallableTransition(mdp.dynamics, lambda s, a, n: mdp.reward(s, a)),
            qvalue,
            action_spec=Categorical(2),
            horizon=k,
            gamma=mdp.gamma,
        )
        for states in (1, 4096):
            if quick and states == 4096 and k == 8:
                continue
            obs = torch.rand(states, 1, device=device)
            td = TensorDict({keys.OBSERVATION: obs}, [states], device=device)
            seconds = timed(lambda planner=planner, td=td: planner(td), repeats, device)
            rows.append(
                f"(a) exhaustive  k={k}  states={states:5d}  {seconds * 1e3:9.2f} ms/call  "
                f"{states / seconds:12.1f} actions/s  ({2**k * states} leaves)"
            )
    return rows


def make_continuous(name: str, device):
    size = SIZES[name]
    obs_dim, act_dim = size["obs_dim"], size["act_dim"]
    torch.manual_seed(0)
    dynamics = Dynamics(obs_dim, act_dim, size["model_cells"]).to(device).eval()
    actor_net = nn.Sequential(mlp(obs_dim, 2 * act_dim, HIDDEN), NormalParamExtractor())
    policy = (
        ProbabilisticActor(
            TensorDictModule(actor_net, in_keys=[keys.OBSERVATION], out_keys=["loc", "scale"]),
            in_keys=["loc", "scale"],
            distribution_class=TanhNormal,
            spec=Bounded(-1.0, 1.0, (act_dim,)),
        )
        .to(device)
        .eval()
    )

    class Critic(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.net = mlp(obs_dim + act_dim, 1, HIDDEN)

        def forward(self, obs, action):
            return self.net(torch.cat([obs, action], -1))

    twin_q = [
        TensorDictModule(
            Critic().to(device).eval(),
            in_keys=[keys.OBSERVATION, keys.ACTION],
            out_keys=[keys.STATE_ACTION_VALUE],
        )
        for _ in range(2)
    ]
    layers = {
        "model": [obs_dim + act_dim, *size["model_cells"], obs_dim],
        "policy": [obs_dim, *HIDDEN, 2 * act_dim],
        "q": [obs_dim + act_dim, *HIDDEN, 1],
    }
    flops = {name: linear_flops(sizes) for name, sizes in layers.items()}
    flops["q"] *= 2  # twin Q
    return dynamics, policy, twin_q, flops, obs_dim, act_dim, layers


def autocast(fn: Callable[[], object], device: torch.device, dtype: torch.dtype | None):
    """``fn`` run under ``torch.autocast(dtype)`` (matmuls in ``dtype``), or as is."""
    if dtype is None:
        return fn

    def call():
        with torch.autocast(device.type, dtype=dtype):
            return fn()

    return call


def bench_continuous(
    name: str,
    device,
    repeats: dict,
    peak: float,
    dtype: torch.dtype | None = None,
    compile: bool = False,
    keep_elites: int = 0,
    inductor_passes: bool = False,
) -> list[str]:
    """``repeats``: states -> timed repeats (only the first size is warmed up: same code).

    ``dtype``: both planners under ``torch.autocast`` (same precision side by side);
    ``compile``: also BOOTS with ``compile=True`` (every size warmed up: a new input shape
    compiles anew, which the warm-up call absorbs); ``keep_elites``: also compiled
    ``cem_noise`` carrying that many elites (needs ``compile``); ``inductor_passes``: also
    compiled ``cem_noise`` with the graph passes of ``bench/inductor_passes.py``."""
    dynamics, policy, twin_q, flops, obs_dim, act_dim, layers = make_continuous(name, device)

    def boots_planner(method: str, compiled: bool, keep: int = 0) -> BootsPlanner:
        # cem_action starts at the policy's imagined plan (action_init="policy"): the variant
        # whose plan quality matched cem_noise's (docs/planner.md)
        cem = CEM if method == "cem_noise" else dataclasses.replace(CEM, action_init="policy")
        cem = dataclasses.replace(cem, keep_elites=keep)
        return BootsPlanner(
            CallableTransition(dynamics, forward_reward),
            twin_q,
            action_spec=Bounded(-1.0, 1.0, (act_dim,)),
            horizon=K,
            gamma=0.99,
            policy=policy,
            method=method,
            cem=cem,
            seed=0,
            compile=compiled,
        )

    population = CEM.num_candidates * CEM.num_iterations
    # per candidate and iteration: k model steps, and the twin Q at the leaf; cem_noise also
    # k policy calls at the imagined states s_1..s_k (a_k optimised; the root's policy call is
    # shared by all candidates); cem_action searches actions as CEMPlanner does
    cem_flops = population * K * flops["model"]
    action_flops = cem_flops + population * flops["q"]
    noise_flops = action_flops + population * K * flops["policy"]
    # cem_action's policy plan: one row per call, k model steps, k + 1 points x 3 policy calls
    action_flops += K * flops["model"] + (K + 1) * 3 * flops["policy"]
    root_flops = CEM.num_iterations * flops["policy"]  # the shared root call
    noise_flops += root_flops
    # with bench/inductor_passes.py, the first model step multiplies the root's observation
    # columns of the first layer once per root, not per candidate (`share_broadcast_rows`)
    root_columns = 2 * obs_dim * layers["model"][1]

    def shared_root_flops(total: float, rolled_out: int) -> float:
        return total - (rolled_out - CEM.num_iterations) * root_columns

    def kept_noise_flops(kept: int, cem: CEMConfig = CEM) -> float:
        """cem_noise's FLOPs with search ``cem`` and ``kept`` elites: N - E new rollouts after
        the first round, each the FLOPs of one of ``CEM``'s; the shared root once per round."""
        per_rollout = (noise_flops - root_flops) / population
        rolled_out = cem.num_candidates + (cem.num_iterations - 1) * (cem.num_candidates - kept)
        return per_rollout * rolled_out + cem.num_iterations * flops["policy"]

    planners = {"BOOTS cem_noise": (boots_planner("cem_noise", False), noise_flops)}
    if compile:
        planners["BOOTS cem_noise compiled"] = (boots_planner("cem_noise", True), noise_flops)
    with_passes = set()
    if compile and inductor_passes:
        planners["BOOTS cem_noise passes"] = (
            boots_planner("cem_noise", True),
            shared_root_flops(noise_flops, population),
        )
        with_passes.add("BOOTS cem_noise passes")
    if compile and keep_elites:
        label = f"BOOTS cem_noise keep {keep_elites}"
        planners[label] = (
            boots_planner("cem_noise", True, keep_elites),
            kept_noise_flops(keep_elites),
        )
    if compile:  # what a user gets with no settings: PlannerConfig's defaults (they compile)
        for label, settings in (
            ("BOOTS defaults", {}),
            ("BOOTS search=paper", {"cem": CEMConfig(search="paper")}),
        ):
            planner = BootsPlanner(
                CallableTransition(dynamics, forward_reward),
                twin_q,
                action_spec=Bounded(-1.0, 1.0, (act_dim,)),
                policy=policy,
                seed=0,
                **settings,
            )  # search=paper: the authors' 500 x 5, otherwise the defaults (50 kept elites)
            cem = planner.config.cem
            planners[label] = (planner, kept_noise_flops(cem.keep_elites, cem))
    planners["BOOTS cem_action"] = (boots_planner("cem_action", False), action_flops)
    if compile:
        planners["BOOTS cem_action compiled"] = (boots_planner("cem_action", True), action_flops)
    env = ModelEnv(dynamics, obs_dim, act_dim, device)
    cem_planner = CEMPlanner(
        env,
        planning_horizon=K,
        optim_steps=CEM.num_iterations,
        num_candidates=CEM.num_candidates,
        top_k=CEM.num_elites,
    )
    planners["TorchRL CEMPlanner"] = (cem_planner, cem_flops)
    rows = []
    for i, (states, count) in enumerate(repeats.items()):
        obs = torch.randn(states, obs_dim, device=device)
        # step 0: each call starts an episode (no warm start carried between timed calls)
        steps = torch.zeros(states, 1, dtype=torch.long, device=device)
        td = TensorDict({keys.OBSERVATION: obs, keys.STEP_COUNT: steps}, [states], device=device)
        calls = [
            autocast(
                passes_around(lambda td=td, p=planner: p(td.clone()))
                if label in with_passes
                else (lambda td=td, p=planner: p(td.clone())),
                device,
                dtype,
            )
            for label, (planner, _) in planners.items()
        ]
        with torch.no_grad():
            samples = timed_alternating(calls, count, device, warmup=i == 0 or compile)
        seconds = dict(zip(planners, map(statistics.median, samples), strict=True))
        spread = dict(zip(planners, map(quartiles_ms, samples), strict=True))
        rows.append(f"    ({count} timed repeat(s), median)")
        for label, t in seconds.items():
            rate = states * planners[label][1] / t
            rows.append(
                f"({'c' if label.startswith('TorchRL') else 'b'}) {label:26s} {name:11s} "
                f"states={states:3d}  {t * 1e3:9.1f} ms/call  {states / t:9.2f} actions/s  "
                f"{rate / 1e9:7.1f} GFLOP/s ({100 * rate / peak:5.1f}% of matmul)"
                f"{spread[label]}"
            )
        t_cem = seconds["TorchRL CEMPlanner"]
        for label, t in seconds.items():
            if label.startswith("BOOTS"):
                work = planners[label][1] / cem_flops
                rows.append(
                    f"    speed ratio {label}/CEMPlanner (actions/s) = {t_cem / t:5.2f}x  "
                    f"(it does {work:.2f}x the FLOPs; per FLOP {t_cem * work / t:.2f}x)"
                )
        if compile:
            for method in ("cem_noise", "cem_action"):
                ratio = seconds[f"BOOTS {method}"] / seconds[f"BOOTS {method} compiled"]
                rows.append(f"    BOOTS {method} compiled / eager speed-up = {ratio:5.2f}x")
        if compile:
            ratio = seconds["BOOTS defaults"] / seconds["BOOTS search=paper"]
            work = planners["BOOTS defaults"][1] / planners["BOOTS search=paper"][1]
            rows.append(
                f"    time ratio BOOTS defaults / BOOTS search=paper (CEM 500 x 5) = {ratio:5.2f}x"
                f"  (it does {work:.2f}x the FLOPs)"
            )
        if with_passes:
            ratio = seconds["BOOTS cem_noise compiled"] / seconds["BOOTS cem_noise passes"]
            rows.append(f"    inductor passes speed-up (compiled cem_noise) = {ratio:5.2f}x")
        if dtype is None:
            rows.append(matmul_floor(layers, states, seconds, device, keep_elites))
    return rows


def passes_around(call: Callable) -> Callable:
    """``call`` inside ``with_inductor_passes()`` (the planner compiles on its first call)."""
    from inductor_passes import with_inductor_passes

    def wrapped():
        with with_inductor_passes():
            return call()

    return wrapped


def matmul_floor(
    layers: dict, states: int, seconds: dict, device: torch.device, keep_elites: int = 0
) -> str:
    """The fastest each planner could be on this machine: its matmuls alone, bias-free, as
    chains of the same shapes (``matmul_chain_seconds``), and the best BOOTS/CEMPlanner ratio
    that floor allows against the CEMPlanner time just measured."""
    rows = states * CEM.num_candidates
    chain = {name: matmul_chain_seconds(sizes, rows, device) for name, sizes in layers.items()}
    iterations = CEM.num_iterations
    floor_cem = iterations * K * chain["model"]
    floor_action = floor_cem + iterations * 2 * chain["q"]
    floor_noise = floor_action + iterations * K * chain["policy"]
    t_cem = seconds["TorchRL CEMPlanner"]
    kept = ""
    if keep_elites:
        rolled_out = CEM.num_candidates + (iterations - 1) * (CEM.num_candidates - keep_elites)
        floor_kept = floor_noise * rolled_out / (iterations * CEM.num_candidates)
        kept = f", cem_noise keep {keep_elites} (compiled) >= {floor_kept * 1e3:.1f} ms"
    return (
        f"    matmul floor (bias-free matmul chains of the same shapes, timed now): CEMPlanner "
        f">= {floor_cem * 1e3:.1f} ms, BOOTS cem_action >= {floor_action * 1e3:.1f} ms, "
        f"cem_noise >= {floor_noise * 1e3:.1f} ms{kept}: against the measured CEMPlanner at "
        f"most {t_cem / floor_action:.2f}x / {t_cem / floor_noise:.2f}x"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and sizes")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument(
        "--autocast",
        choices=["bfloat16", "float16"],
        default=None,
        help="run both CEM planners under torch.autocast (matmuls in this dtype)",
    )
    parser.add_argument("--skip-exhaustive", action="store_true")
    parser.add_argument(
        "--compile", action="store_true", help="also time BOOTS with compile=True (torch.compile)"
    )
    parser.add_argument(
        "--one-state-repeats",
        type=int,
        default=0,
        help="timed repeats (alternated calls) at one state (default: 9 / 5 quick, 15 / 9)",
    )
    parser.add_argument(
        "--one-state-only", action="store_true", help="skip the batched (16 / 64 state) calls"
    )
    parser.add_argument(
        "--inductor-passes",
        action="store_true",
        help="with --compile: also compiled cem_noise with bench/inductor_passes.py's passes",
    )
    parser.add_argument(
        "--keep-elites",
        type=int,
        default=0,
        help="with --compile: also compiled cem_noise with CEMConfig(keep_elites=E)",
    )
    args = parser.parse_args()
    if (args.keep_elites or args.inductor_passes) and not args.compile:
        parser.error("--keep-elites and --inductor-passes need --compile")
    dtype = getattr(torch, args.autocast) if args.autocast else None
    if args.threads:
        torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    print(machine(), f"| device: {device} | autocast: {args.autocast or 'off'}")
    peak = matmul_rate(device)
    print(f"measured dense float32 matmul (2048^3): {peak / 1e9:.1f} GFLOP/s")
    repeats = 2 if args.quick else 5
    if not args.skip_exhaustive:
        for row in bench_exhaustive(device, repeats, args.quick):
            print(row, flush=True)
    # The 64-state Humanoid call is ~1.5 TFLOP: one timed repeat keeps the run near 5 minutes.
    plan = {
        "HalfCheetah": {1: 9, 16: 1} if args.quick else {1: 15, 64: 2},
        "Humanoid": {1: 5, 16: 1} if args.quick else {1: 9, 64: 1},
    }
    for repeats_of in plan.values():
        if args.one_state_repeats:
            repeats_of[1] = args.one_state_repeats
        if args.one_state_only:
            repeats_of.pop(max(repeats_of))
    for name in SIZES:
        rows = bench_continuous(
            name,
            device,
            plan[name],
            peak,
            dtype,
            args.compile,
            args.keep_elites,
            args.inductor_passes,
        )
        for row in rows:
            print(row, flush=True)
    print(
        f"dense float32 matmul re-measured at the end: {matmul_rate(device) / 1e9:.1f} GFLOP/s "
        f"(load average {os.getloadavg()[0]:.2f})"
    )


if __name__ == "__main__":
    main()
