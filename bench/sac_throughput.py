"""SAC updates per second: our loop (TorchRL SACLoss + replay sampling) vs plain PyTorch.

    python bench/sac_throughput.py                  # 256x256 nets, batch 256, HalfCheetah sizes
    python bench/sac_throughput.py --updates 100 --threads 1
    python bench/sac_throughput.py --compile        # + torch.compile rows (plain and ours)
    python bench/sac_throughput.py --device cuda --compile   # + CUDA graphs (reduce-overhead)

Same run, alternating rounds. Rows: plain-PyTorch SAC update on a fixed batch; ours on the same
fixed batch (``SACAgent.update``, i.e. the loss-module cost); ours with ``buffer.sample()``
(the recipe's inner loop); ours with ``sac.deactivate_vmap=false sac.fused_adam=false`` (the
defaults before issue 15: TorchRL's vmap over the critics, unfused Adam). With
``--compile``: both updates under ``torch.compile`` (ours: ``sac.compile=true``; the plain one
also with ``ReLUFromOutput``, the ReLU our compiled nets use), and on CUDA also with
``mode="reduce-overhead"`` (CUDA graphs). Issue target: ours >= 1.0x plain eager
(docs/sac.md has what was measured).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from pathlib import Path

import torch
from torch import nn

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe_machine  # noqa: E402
from torchrl.data import LazyTensorStorage, ReplayBuffer  # noqa: E402

from boots_trl.agents.sac import ReLUFromOutput, SACConfig, make_sac  # noqa: E402
from boots_trl.envs import make_mujoco_env  # noqa: E402


def mlp(inp: int, out: int, hidden: int, relu: type[nn.Module] = nn.ReLU) -> nn.Sequential:
    """Two hidden ReLU layers."""
    return nn.Sequential(
        nn.Linear(inp, hidden), relu(), nn.Linear(hidden, hidden), relu(),
        nn.Linear(hidden, out),
    )  # fmt: skip


class PlainSAC:
    """CleanRL-style SAC update (twin Q, auto alpha, tanh-Gaussian actor, soft targets)."""

    def __init__(
        self, obs_dim: int, act_dim: int, hidden: int, lr: float = 3e-4, device="cpu",
        relu: type[nn.Module] = nn.ReLU,
    ):  # fmt: skip
        self.actor = mlp(obs_dim, 2 * act_dim, hidden, relu).to(device)
        self.q = nn.ModuleList([mlp(obs_dim + act_dim, 1, hidden, relu) for _ in range(2)])
        self.q.to(device)
        self.q_target = nn.ModuleList([mlp(obs_dim + act_dim, 1, hidden) for _ in range(2)])
        self.q_target.to(device).load_state_dict(self.q.state_dict())
        self.log_alpha = torch.zeros((), requires_grad=True, device=device)
        self.target_entropy = -float(act_dim)
        self.opt_q = torch.optim.Adam(self.q.parameters(), lr=lr)
        self.opt_actor = torch.optim.Adam(self.actor.parameters(), lr=lr)
        self.opt_alpha = torch.optim.Adam([self.log_alpha], lr=lr)

    def sample(self, obs):
        loc, log_std = self.actor(obs).chunk(2, -1)
        std = log_std.clamp(-20, 2).exp()
        u = loc + std * torch.randn_like(loc)
        action = torch.tanh(u)
        log_prob = torch.distributions.Normal(loc, std).log_prob(u).sum(-1, keepdim=True)
        log_prob = log_prob - torch.log1p(-action.pow(2) + 1e-6).sum(-1, keepdim=True)
        return action, log_prob

    def update(self, obs, action, reward, next_obs, terminated, gamma=0.99, tau=5e-3):
        alpha = self.log_alpha.exp().detach()
        with torch.no_grad():
            next_action, next_log_prob = self.sample(next_obs)
            x = torch.cat([next_obs, next_action], -1)
            q_next = torch.min(self.q_target[0](x), self.q_target[1](x)) - alpha * next_log_prob
            target = reward + gamma * (1 - terminated) * q_next
        x = torch.cat([obs, action], -1)
        q_loss = sum(0.5 * (q(x) - target).pow(2).mean() for q in self.q)
        self.opt_q.zero_grad()
        q_loss.backward()
        self.opt_q.step()
        new_action, log_prob = self.sample(obs)
        x = torch.cat([obs, new_action], -1)
        actor_loss = (alpha * log_prob - torch.min(self.q[0](x), self.q[1](x))).mean()
        self.opt_actor.zero_grad()
        actor_loss.backward()
        self.opt_actor.step()
        alpha_loss = -(self.log_alpha * (log_prob.detach() + self.target_entropy)).mean()
        self.opt_alpha.zero_grad()
        alpha_loss.backward()
        self.opt_alpha.step()
        with torch.no_grad():
            for p, tp in zip(self.q.parameters(), self.q_target.parameters(), strict=True):
                tp.lerp_(p, tau)


def rate(fn, updates: int, device: torch.device | None = None) -> float:
    """Updates per second of ``fn`` called ``updates`` times (synchronised on CUDA)."""
    cuda = device is not None and device.type == "cuda"
    if cuda:
        torch.cuda.synchronize()
    tic = time.perf_counter()
    for _ in range(updates):
        fn()
    if cuda:
        torch.cuda.synchronize()
    return updates / (time.perf_counter() - tic)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="HalfCheetah")
    parser.add_argument("--hidden", type=int, default=256)
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--updates", type=int, default=200, help="per round")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--compile", action="store_true", help="add the torch.compile rows")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    device = torch.device(args.device)
    print(describe_machine())
    env = make_mujoco_env(args.env, sim_state=False, device=device)
    cells = (args.hidden, args.hidden)
    sac_cfg = SACConfig(actor_cells=cells, qvalue_cells=cells, batch_size=args.batch)
    agent = make_sac(env, sac_cfg)  # the defaults: deactivate_vmap + fused Adam (issue 15)
    before = make_sac(env, dataclasses.replace(sac_cfg, deactivate_vmap=False, fused_adam=False))
    with torch.no_grad():
        data = env.rollout(2000, agent.actor, break_when_any_done=False).exclude("loc", "scale")
    buffer = ReplayBuffer(storage=LazyTensorStorage(10_000, device=device), batch_size=args.batch)
    buffer.extend(data)
    batch = buffer.sample()
    obs_dim, act_dim = batch["observation"].shape[-1], batch["action"].shape[-1]
    plain = PlainSAC(obs_dim, act_dim, args.hidden, device=device)
    tensors = (
        batch["observation"],
        batch["action"],
        batch["next", "reward"],
        batch["next", "observation"],
        batch["next", "terminated"].float(),
    )
    cases = {
        "plain PyTorch (fixed batch)": lambda: plain.update(*tensors),
        "ours: SACAgent.update (fixed batch)": lambda: agent.update(batch),
        "ours: old default, vmap + unfused Adam": lambda: before.update(batch),
        "ours: buffer.sample + update (recipe loop)": lambda: agent.update(buffer.sample()),
        "ours: buffer.sample only": lambda: buffer.sample(),
    }
    if args.compile:
        compiled = make_sac(env, dataclasses.replace(sac_cfg, compile=True))
        plain_compiled = torch.compile(plain.update)
        # the plain update with the ReLU our compiled nets use (no bool masks: docs/sac.md)
        plain_relu = PlainSAC(obs_dim, act_dim, args.hidden, device=device, relu=ReLUFromOutput)
        plain_relu_compiled = torch.compile(plain_relu.update)
        cases["plain PyTorch, torch.compile (fixed batch)"] = lambda: plain_compiled(*tensors)
        cases["plain, torch.compile + ReLUFromOutput"] = lambda: plain_relu_compiled(*tensors)
        cases["ours: sac.compile=true (fixed batch)"] = lambda: compiled.update(batch)
        cases["ours: sac.compile=true + buffer.sample"] = lambda: compiled.update(buffer.sample())
        if device.type == "cuda":  # CUDA graphs through inductor
            plain_graphs = torch.compile(plain.update, mode="reduce-overhead")
            ours_graphs = make_sac(
                env, dataclasses.replace(sac_cfg, compile=True, compile_mode="reduce-overhead")
            ).update
            cases["plain PyTorch, reduce-overhead (fixed batch)"] = lambda: plain_graphs(*tensors)
            cases["ours: sac.compile_mode=reduce-overhead"] = lambda: ours_graphs(batch)
    for name, fn in cases.items():  # warm up (and compile)
        tic = time.perf_counter()
        rate(fn, 5, device)
        if "compile" in name or "reduce" in name:
            print(f"  warm-up incl. compilation, {name}: {time.perf_counter() - tic:.1f} s")
    results: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(args.rounds):
        for name, fn in cases.items():
            results[name].append(rate(fn, args.updates, device))
    plain_rate = statistics.median(results["plain PyTorch (fixed batch)"])
    print(
        f"SAC update on {device}, {args.env} obs {obs_dim} act {act_dim}, "
        f"{args.hidden}x{args.hidden}, batch {args.batch}, {args.rounds} rounds x {args.updates} "
        "updates (median):"
    )
    for name, values in results.items():
        median = statistics.median(values)
        unit = "samples/s" if "only" in name else "updates/s"
        print(f"  {name:50s} {median:9.1f} {unit}   {median / plain_rate:5.2f}x plain eager")
    # where the time goes in ours: loss forward vs backward + optimiser steps
    losses = None
    tic = time.perf_counter()
    for _ in range(args.updates):
        losses = agent.loss(batch)
    forward = (time.perf_counter() - tic) / args.updates
    del losses
    total = 1.0 / statistics.median(results["ours: SACAgent.update (fixed batch)"])
    sample = 1.0 / statistics.median(results["ours: buffer.sample only"])
    print(
        f"  ours per update: {1e3 * total:.2f} ms = SACLoss forward {1e3 * forward:.2f} ms + "
        f"backward/Adam/SoftUpdate {1e3 * (total - forward):.2f} ms; + sampling "
        f"{1e3 * sample:.2f} ms"
    )


if __name__ == "__main__":
    main()
