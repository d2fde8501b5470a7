"""Pure tensor maths of the BOOTS planner (`alg:boots`, `equ:boots-q`, `thm:planning`).

Every function takes tensors (and, for the searches, the model as callables) and returns
tensors; none keeps state. Shapes use ``M`` for the flattened batch of root states, ``F``
for the frontier / candidates of one root, ``N`` for CEM candidates, ``k`` for the planning
horizon, ``K`` for the number of optimised action steps (``k`` or ``k + 1``), ``A`` for the
number of discrete actions, ``D`` for the observation size and ``d`` for the action size.

Model callables used by the searches:

- ``step_fn(obs [M, F, D], action [M, F] int64 | [M, F, d], depth: int)`` returns
  ``(next_obs [M, F, D], reward [M, F, 1], done [M, F, 1] bool)``;
- ``q_fn(obs [M, F, D], depth: int)`` returns the discrete action values ``[M, F, A]``
  of the imagined state reached after ``depth`` steps;
- ``q_fn(obs [M, F, D], action [M, F, d], depth: int)`` returns ``[M, F, 1]`` (continuous).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch

# defined with the planner's settings (torch-free); importable from here too
from boots_trl.planners.config import OBJECTIVES, REDUCTIONS, objective_weights  # noqa: F401


def accumulate_reward(
    returns: torch.Tensor,
    alive: torch.Tensor,
    reward: torch.Tensor,
    done: torch.Tensor,
    weight: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """One step of the done-masked sum in `equ:boots-q`: ``G += w_h * alive_h * r_h``.

    ``alive_{h+1} = alive_h * (1 - done_h)``: once a branch is predicted done, its later
    rewards and its terminal ``Q`` count zero. ``returns, alive, reward: [*S, 1]`` (float),
    ``done: [*S, 1]`` (bool). Returns the new ``(returns, alive)``, same shapes.
    """
    returns = returns + weight * alive * reward
    alive = alive * (~done).to(alive.dtype)
    return returns, alive


def add_terminal_value(
    returns: torch.Tensor, alive: torch.Tensor, value: torch.Tensor, weight: float
) -> torch.Tensor:
    """Bootstrap term of `equ:boots-q`: ``G + w_k * alive_k * Q(s_k, a_k)``; all ``[*S, 1]``."""
    return returns + weight * alive * value


def reduce_ensemble(values: torch.Tensor, dim: int = 0, reduction: str = "min") -> torch.Tensor:
    """Reduce an ensemble / twin-Q axis ``dim`` of ``values: [..., E, ...]`` by min, mean or max."""
    if reduction == "min":
        return values.amin(dim)
    if reduction == "mean":
        return values.mean(dim)
    if reduction == "max":
        return values.amax(dim)
    raise ValueError(f"ensemble reduction must be one of {REDUCTIONS}, got {reduction!r}")


def reduce_member_returns(
    returns: torch.Tensor, num_members: int, reduction: str = "mean", lcb_coef: float = 1.0
) -> torch.Tensor:
    """Candidate returns over model members (PETS-style uncertainty; not in the paper).

    ``returns: [M, N * E, 1]`` with candidate ``n``'s ``E`` member rollouts at rows
    ``n E .. n E + E - 1``. ``"mean"``: the expected return over members; ``"min"``: the
    worst member; ``"lcb"``: ``mean - c * std`` (population std). Returns ``[M, N, 1]``.
    """
    per_member = returns.reshape(returns.shape[0], -1, num_members)  # [M, N, E]
    if reduction == "mean":
        value = per_member.mean(-1)
    elif reduction == "min":
        value = per_member.amin(-1)
    elif reduction == "lcb":
        value = per_member.mean(-1) - lcb_coef * per_member.std(-1, correction=0)
    else:
        raise ValueError(f"member reduction must be 'mean', 'min' or 'lcb', got {reduction!r}")
    return value.unsqueeze(-1)


def action_sequences(num_actions: int, k: int, device: torch.device | None = None) -> torch.Tensor:
    """All ``A^k`` discrete action sequences, ``a_0`` most significant: ``[A^k, k]`` int64."""
    if k == 0:
        return torch.zeros(1, 0, dtype=torch.long, device=device)
    grids = torch.meshgrid(
        *[torch.arange(num_actions, device=device) for _ in range(k)], indexing="ij"
    )
    return torch.stack([g.reshape(-1) for g in grids], dim=-1)


def exhaustive_bytes(
    num_roots: int, num_actions: int, k: int, obs_dim: int, itemsize: int, extra_per_leaf: int = 0
) -> int:
    """Peak bytes of the last depth of exhaustive search: ``M * A^k * (3 D + A + 4 + extra)``."""
    per_leaf = 3 * obs_dim + num_actions + 4 + extra_per_leaf
    return num_roots * num_actions**k * per_leaf * itemsize


def _terminal(action_values: torch.Tensor, last_action: torch.Tensor | None) -> torch.Tensor:
    """``max_a Q(s_k, a)``, or ``Q(s_k, last_action)`` when given; returns ``[..., 1]``."""
    if last_action is None:
        return action_values.amax(-1, keepdim=True)
    return action_values.gather(-1, last_action.unsqueeze(-1))


def exhaustive_search(
    obs: torch.Tensor,
    step_fn: Callable,
    q_fn: Callable,
    num_actions: int,
    k: int,
    reward_weights: Sequence[float],
    terminal_weight: float,
    terminal_action: str = "max",
) -> torch.Tensor:
    """Exact `equ:boots-q` over all ``A^k`` sequences: value of each first action, ``[M, A]``.

    ``values[m, a] = max_{a_1..a_{k-1}} [sum_h w_h r_h + w_k Q_k]`` with ``a_0 = a``, where
    ``Q_k = max_{a_k} Q(s_k, a_k)`` (``terminal_action="max"``, the paper) or
    ``Q(s_k, a_{k-1})`` (``"previous"``, the authors' code). The tree is expanded depth by
    depth: the frontier at depth ``h`` is ``[M, A^h, D]`` and each depth makes one batched
    ``step_fn`` call, so prefixes are shared. ``k = 0`` returns ``w_0 Q(s_0, .)``: greedy.
    Args: ``obs: [M, D]``; ``reward_weights``: ``k`` floats (see `objective_weights`).
    """
    if k == 0:
        return terminal_weight * q_fn(obs.unsqueeze(1), 0).squeeze(1)
    num_roots = obs.shape[0]
    frontier = obs.unsqueeze(1)  # [M, 1, D]
    returns = obs.new_zeros(num_roots, 1, 1)
    alive = obs.new_ones(num_roots, 1, 1)
    actions = torch.arange(num_actions, device=obs.device)
    last = None
    for h in range(k):
        width = frontier.shape[1] * num_actions
        frontier = frontier.repeat_interleave(num_actions, dim=1)  # [M, A^{h+1}, D]
        returns = returns.repeat_interleave(num_actions, dim=1)
        alive = alive.repeat_interleave(num_actions, dim=1)
        last = actions.repeat(width // num_actions).expand(num_roots, width)  # [M, A^{h+1}]
        frontier, reward, done = step_fn(frontier, last, h)
        returns, alive = accumulate_reward(returns, alive, reward, done, reward_weights[h])
    previous = last if terminal_action == "previous" else None
    leaf = _terminal(q_fn(frontier, k), previous)
    returns = add_terminal_value(returns, alive, leaf, terminal_weight)  # [M, A^k, 1]
    return returns.reshape(num_roots, num_actions, -1).amax(-1)


def beam_search(
    obs: torch.Tensor,
    step_fn: Callable,
    q_fn: Callable,
    num_actions: int,
    k: int,
    reward_weights: Sequence[float],
    terminal_weight: float,
    beam_width: int,
    terminal_action: str = "max",
) -> torch.Tensor:
    """Beam approximation of `exhaustive_search` for large ``A^k``; returns ``[M, A]``.

    At each depth every kept partial sequence is expanded by all ``A`` actions and the top
    ``beam_width`` by ``partial return + gamma_h * alive * max_a Q(s_h, a)`` (``gamma_h`` the
    next reward weight) survive. First
    actions without a surviving sequence get ``-inf``. Exact when ``beam_width >= A^(k-1)``.
    """
    if k == 0:
        return exhaustive_search(obs, step_fn, q_fn, num_actions, 0, [], terminal_weight)
    num_roots = obs.shape[0]
    frontier = obs.unsqueeze(1)
    returns = obs.new_zeros(num_roots, 1, 1)
    alive = obs.new_ones(num_roots, 1, 1)
    first = torch.zeros(num_roots, 1, dtype=torch.long, device=obs.device)
    actions = torch.arange(num_actions, device=obs.device)
    last = first
    for h in range(k):
        width = frontier.shape[1] * num_actions
        frontier = frontier.repeat_interleave(num_actions, dim=1)
        returns = returns.repeat_interleave(num_actions, dim=1)
        alive = alive.repeat_interleave(num_actions, dim=1)
        last = actions.repeat(width // num_actions).expand(num_roots, width)
        first = last if h == 0 else first.repeat_interleave(num_actions, dim=1)
        frontier, reward, done = step_fn(frontier, last, h)
        returns, alive = accumulate_reward(returns, alive, reward, done, reward_weights[h])
        if h < k - 1 and width > beam_width:
            heuristic = q_fn(frontier, h + 1).amax(-1, keepdim=True)
            score = add_terminal_value(returns, alive, heuristic, reward_weights[h + 1])
            keep = score.squeeze(-1).topk(beam_width, dim=1).indices  # [M, W]
            frontier = frontier.gather(1, keep.unsqueeze(-1).expand(-1, -1, frontier.shape[-1]))
            returns = returns.gather(1, keep.unsqueeze(-1))
            alive = alive.gather(1, keep.unsqueeze(-1))
            first = first.gather(1, keep)
            last = last.gather(1, keep)
    previous = last if terminal_action == "previous" else None
    leaf = _terminal(q_fn(frontier, k), previous)
    total = add_terminal_value(returns, alive, leaf, terminal_weight).squeeze(-1)  # [M, F]
    values = total.new_full((num_roots, num_actions), float("-inf"))
    return values.scatter_reduce(1, first, total, reduce="amax")


def shooting_returns(
    obs: torch.Tensor,
    samples: torch.Tensor,
    act_fn: Callable,
    step_fn: Callable,
    q_fn: Callable,
    k: int,
    reward_weights: Sequence[float],
    terminal_weight: float,
    terminal_action: str = "optimise",
) -> tuple[torch.Tensor, torch.Tensor]:
    """`equ:boots-q` for ``N`` continuous candidates per root (CEM).

    ``a_h = act_fn(s_h, samples[..., h, :], h)``: the policy reparametrisation
    ``tanh(loc(s_h) + scale(s_h) xi_h)`` (noise space) or a projection (action space), so the
    policy is evaluated at the *imagined* state. The terminal action is ``a_k`` from
    ``samples[..., k, :]`` (``"optimise"``: the max over ``a_k`` of the paper is searched by
    the optimiser, ``K = k + 1``) or ``a_{k-1}`` (``"previous"``, the authors' code, ``K = k``).
    Args: ``obs: [M, N, D]``, ``samples: [M, N, K, d]``.
    Returns: ``(returns [M, N, 1], first_action [M, N, d])``.
    """
    returns = obs.new_zeros(*obs.shape[:-1], 1)
    alive = torch.ones_like(returns)
    action = first = None
    for h in range(k):
        action = act_fn(obs, samples[..., h, :], h)
        first = action if h == 0 else first
        obs, reward, done = step_fn(obs, action, h)
        returns, alive = accumulate_reward(returns, alive, reward, done, reward_weights[h])
    if terminal_action == "optimise":
        action = act_fn(obs, samples[..., k, :], k)
    elif terminal_action != "previous":
        raise ValueError(
            f"terminal_action must be 'optimise' or 'previous', got {terminal_action!r}"
        )
    first = action if first is None else first
    returns = add_terminal_value(returns, alive, q_fn(obs, action, k), terminal_weight)
    return returns, first


def cem_update(
    mean: torch.Tensor,
    std: torch.Tensor,
    samples: torch.Tensor,
    scores: torch.Tensor,
    num_elites: int,
    smoothing: float,
    elite_idx: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Cross-entropy step (`alg:boots` uses CEM): refit ``N(mean, std)`` to the elites.

    ``mean <- smoothing * mean + (1 - smoothing) * mean(elites)``, the same for ``std`` with
    the population (biased) std of the elites, as in the authors' planner (no std floor).
    Args: ``mean, std: [M, K, d]``, ``samples: [M, N, K, d]``, ``scores: [M, N]``;
    ``elite_idx [M, E]``: the elites' indices if already ranked (else ``scores.topk``).
    """
    if elite_idx is None:
        elite_idx = scores.topk(num_elites, dim=1).indices  # [M, E]
    index = elite_idx[:, :, None, None].expand(-1, -1, *samples.shape[2:])
    elites = samples.gather(1, index)
    new_mean = elites.mean(1)
    new_std = elites.std(1, correction=0)
    return (
        smoothing * mean + (1.0 - smoothing) * new_mean,
        smoothing * std + (1.0 - smoothing) * new_std,
    )


# candidates carried between CEM iterations: (samples [M, E, K, d], scores [M, E], first [M, E, d])
Kept = tuple[torch.Tensor, torch.Tensor, torch.Tensor]


def keep_best(
    samples: torch.Tensor,
    scores: torch.Tensor,
    first: torch.Tensor,
    num_kept: int,
    ranked: torch.Tensor | None = None,
) -> Kept:
    """The ``num_kept`` best candidates of a population, carried into the next CEM iteration
    (iCEM's elite memory, Pinneri et al. 2020): ``(samples [M, E, K, d], scores [M, E],
    first_action [M, E, d])``, best first. ``ranked [M, >= E]``: the population's indices
    best first, if already ranked (else ``scores.topk``)."""
    if ranked is not None and ranked.shape[1] >= num_kept:
        best = ranked[:, :num_kept]
    else:
        best = scores.topk(num_kept, dim=1).indices  # [M, E]
    kept_samples = samples.gather(1, best[:, :, None, None].expand(-1, -1, *samples.shape[2:]))
    kept_first = first.gather(1, best[:, :, None].expand(-1, -1, first.shape[-1]))
    return kept_samples, scores.gather(1, best), kept_first


def cem_iteration(
    roots: torch.Tensor,
    noise: torch.Tensor,
    mean: torch.Tensor,
    std: torch.Tensor,
    score_fn: Callable,
    num_elites: int,
    smoothing: float,
    kept: Kept | None = None,
    num_kept: int = 0,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, Kept | None]:
    """One iteration of the CEM of `alg:boots`: candidates ``mean + std * noise`` scored by
    ``score_fn(roots, samples)``, then the elite refit (`cem_update`).

    Stateless (tensors in, tensors out, the model reached only through ``score_fn``), so
    ``torch.compile`` makes a whole iteration (sampling, every rollout, the refit) one
    graph. ``kept``: the previous iteration's
    ``num_kept`` best candidates (`keep_best`), which join the population with the scores
    they had (not rolled out again): the population is ``kept`` plus the new candidates, so
    its best is the best seen in any iteration.
    Args: ``roots: [M, N', D]``, ``noise: [M, N, K, d]`` (standard normal),
    ``mean, std: [M, K, d]``; ``score_fn`` returns
    ``(scores [M, N], first_action [M, N, d])``.
    Returns: ``(scores, first_action)`` of this iteration's population (``kept`` first), the
    refit ``(mean, std)`` and its ``num_kept`` best for the next iteration (``None`` if 0).
    """
    samples = mean.unsqueeze(1) + std.unsqueeze(1) * noise
    scores, first = score_fn(roots, samples)
    if kept is not None:
        samples = torch.cat([kept[0], samples], 1)
        scores = torch.cat([kept[1], scores], 1)
        first = torch.cat([kept[2], first], 1)
    # one ranking for the refit and the kept (topk is best first; num_kept <= num_elites)
    ranked = scores.topk(num_elites, dim=1).indices
    mean, std = cem_update(mean, std, samples, scores, num_elites, smoothing, ranked)
    best = keep_best(samples, scores, first, num_kept, ranked) if num_kept else None
    return scores, first, mean, std, best


def shift_warm_start(
    mean: torch.Tensor,
    std: torch.Tensor,
    init_mean: torch.Tensor,
    init_std: torch.Tensor,
    reset_std: bool = False,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Warm start across real steps: drop step 0, append ``init`` as step ``K-1``.

    ``reset_std`` restarts every step's std at ``init_std`` (the shifted mean is kept), as a
    textbook MPC-CEM does; without it the std CEM shrank to carries over (the authors'),
    which can leave too little spread to leave a local optimum (docs/planner.md).
    Args: ``mean, std: [M, K, d]``; ``init_mean, init_std: [d]``. Returns the same shapes.
    """
    tail_mean = init_mean.expand_as(mean[:, :1])
    shifted_mean = torch.cat([mean[:, 1:], tail_mean], dim=1)
    if reset_std:
        return shifted_mean, init_std.expand_as(std).clone()
    tail_std = init_std.expand_as(std[:, :1])
    return shifted_mean, torch.cat([std[:, 1:], tail_std], dim=1)


def reparametrise(dist: torch.distributions.Distribution, noise: torch.Tensor) -> torch.Tensor:
    """Policy action for noise ``xi``: ``T(loc + scale * xi)``, ``T`` the dist's transforms.

    For TorchRL's `TanhNormal` this is ``tanh(loc + scale * xi)`` mapped affinely to the
    distribution's ``[low, high]`` (exactly what ``rsample`` does with that ``xi``).
    """
    root = getattr(dist, "root_dist", None) or getattr(dist, "base_dist", dist)
    while isinstance(root, torch.distributions.Independent):
        root = root.base_dist
    loc, scale = getattr(root, "loc", None), getattr(root, "scale", None)
    if loc is None or scale is None:
        raise TypeError(
            f"policy distribution {type(dist).__name__} has no Gaussian loc/scale to "
            "reparametrise; use method='cem_action'"
        )
    action = loc + scale * noise
    for transform in getattr(dist, "transforms", ()):
        action = transform(action)
    return action
