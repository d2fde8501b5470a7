"""`CEMSearch`: the continuous optimiser of `alg:boots`, which knows nothing of the model.

It draws ``K``-step candidates, scores them with the function it is given (the planner's
rollouts), refits by `functional.cem_iteration` and keeps, per batch element, the shifted
distribution of the last call as the next call's start (`TD-MPC2`'s warm start), reset where
an episode begins.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import torch

from boots_trl.compile import CompiledOrEager, code_copy, inference_options
from boots_trl.planners.config import PlannerConfig
from boots_trl.planners.functional import cem_iteration, shift_warm_start

# one code copy of `cem_iteration` per (device type, planner settings): dynamo keeps graphs,
# and its limit of 8, per code object, so each setting has room for its own (a first and a
# later iteration per input shape) and planners of one setting share them
_COMPILED_ITERATIONS: dict[tuple[str, PlannerConfig], CompiledOrEager] = {}


def compiled_iteration(device: torch.device, config: PlannerConfig) -> CompiledOrEager:
    """`functional.cem_iteration` compiled for ``device`` (built at first use, then shared)."""
    key = (device.type, config)
    if key not in _COMPILED_ITERATIONS:
        _COMPILED_ITERATIONS[key] = CompiledOrEager(
            code_copy(cem_iteration),
            "BootsPlanner(compile=True)",
            "compile=False",
            dynamic=False,
            options=inference_options(device),
        )
    return _COMPILED_ITERATIONS[key]


class CEMSearch:
    """CEM over ``width`` steps of ``action_dim`` (noise space for ``cem_noise``, the action
    box for ``cem_action``), with its warm-start state ``(mean, std) [M, width, d]``."""

    def __init__(
        self,
        config: PlannerConfig,
        *,
        width: int,
        action_dim: int,
        box: tuple[torch.Tensor, torch.Tensor] | None,
    ) -> None:
        self.config, self.cem = config, config.cem
        self.width, self.action_dim = width, action_dim
        self.box = box  # (low, high) of a cem_action search, else None (noise space)
        self.mean: torch.Tensor | None = None
        self.std: torch.Tensor | None = None
        self.warned_no_episode_starts = False

    def reset(self) -> None:
        """Forget the warm start of every batch element."""
        self.mean = self.std = None

    def initial(self, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(mean, std) [d]``: N(0, init_std) in noise space, the box's centre in action space."""
        if self.box is None:
            zeros = like.new_zeros(self.action_dim)
            return zeros, zeros + self.cem.init_std
        low, high = (bound.to(like) for bound in self.box)
        return (low + high) / 2, self.cem.init_std * (high - low) / 2

    def warm_start(self, starts: torch.Tensor | None, num_roots: int, like: torch.Tensor):
        """``(mean, std) [M, K, d]``: the shifted warm start, reset where ``starts [M]``."""
        shape = (num_roots, self.width, self.action_dim)
        init_mean, init_std = self.initial(like)
        fresh = self.mean is None or self.mean.shape != shape or self.mean.device != like.device
        if fresh or not self.cem.warm_start:
            return init_mean.expand(shape).clone(), init_std.expand(shape).clone()
        mean, std = self.mean.to(like.dtype), self.std.to(like.dtype)
        if starts is None:
            if not self.warned_no_episode_starts:
                self.warned_no_episode_starts = True
                warnings.warn(
                    "BootsPlanner: the input has neither 'is_init' nor 'step_count', so "
                    "episode starts are invisible and the CEM warm start carries over from the "
                    "previous call; add torchrl.envs.InitTracker() (or StepCounter()) to the "
                    "env, or call planner.reset() between episodes",
                    UserWarning,
                    stacklevel=5,
                )
            return mean, std
        reset = starts[:, None, None]
        return (
            torch.where(reset, init_mean.expand(shape), mean),
            torch.where(reset, init_std.expand(shape), std),
        )

    def search(
        self,
        obs: torch.Tensor,
        score_fn: Callable,
        generator: torch.Generator,
        starts: torch.Tensor | None,
        start: tuple[torch.Tensor, torch.Tensor] | None = None,
        record: bool = False,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """``obs [M, D]`` -> ``(first action [M, d], value [M], executed candidate or None)``.

        ``score_fn(roots [M, N E, D], samples [M, N, K, d]) -> (scores [M, N], first [M, N,
        d])``; ``start``: this call's initial ``(mean, std)`` instead of the warm start (the
        policy plan of ``action_init="policy"``); ``record``: also return the executed
        candidate ``[M, K, d]`` in the search space."""
        cem, num_roots = self.cem, obs.shape[0]
        mean, std = start if start is not None else self.warm_start(starts, num_roots, obs)
        compiled = self.config.compile
        iterate = compiled_iteration(obs.device, self.config) if compiled else cem_iteration
        kept = None
        for _ in range(cem.num_iterations):
            num_new = cem.num_candidates - (0 if kept is None else cem.keep_elites)
            roots = obs.unsqueeze(1).expand(num_roots, num_new * self.config.model_members, -1)
            noise_shape = (num_roots, num_new, *mean.shape[1:])
            noise = torch.randn(
                noise_shape, generator=generator, device=mean.device, dtype=mean.dtype
            )
            last = (mean, std, noise, kept)
            scores, first, mean, std, kept = iterate(
                roots, noise, mean, std, score_fn, cem.num_elites, cem.smoothing, kept,
                cem.keep_elites,
            )  # fmt: skip
        value, best = scores.max(-1)
        rows = torch.arange(num_roots, device=obs.device)
        executed = None
        if record:  # the executed candidate, as cem_iteration built the population
            samples = last[0].unsqueeze(1) + last[1].unsqueeze(1) * last[2]
            if last[3] is not None:
                samples = torch.cat([last[3][0], samples], 1)
            executed = samples[rows, best]
        if cem.warm_start and start is None:
            self.mean, self.std = shift_warm_start(
                mean, std, *self.initial(obs), reset_std=cem.warm_start_std == "reset"
            )
        return first[rows, best], value, executed
