"""The paper's 1-D piecewise-linear MDPs (`def:MDP`, `def:ext-MDP`, `sec:pseudo-random`).

A :class:`PiecewiseLinearMDP` is a plain definition: state space [0, 1), actions ``0..A-1``, per
action a piecewise-linear dynamics ``f(., a)`` and reward ``r(., a)``, a finite horizon, a
discount and the initial distribution U(0, 1). The exact solver (:mod:`boots_trl.piecewise`)
reads the piecewise-linear pieces; planners and environments use the batched torch functions
:meth:`PiecewiseLinearMDP.dynamics` and :meth:`PiecewiseLinearMDP.reward`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import torch

from boots_trl.piecewise.functions import PiecewiseLinear

__all__ = [
    "PiecewiseLinearMDP",
    "expressivity_mdp",
    "lipschitz_expressivity_mdp",
    "rand_mdp",
    "semi_rand_mdp",
    "paper_semi_rand_mdp",
]


def _image_bounds(function: PiecewiseLinear) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per piece: value at the (closed) left end, limit at the (open) right end, slope sign."""
    return function.left_values, function.right_limits, np.sign(function.slopes)


def _check_maps_into_unit_interval(action: int, function: PiecewiseLinear) -> None:
    """Raise unless ``function`` maps [0, 1) into [0, 1) (closed ends must stay below 1)."""
    left, right, sign = _image_bounds(function)
    tol = 1e-12  # rounding of kinks computed from printed decimals
    bad = (
        (left < -tol)
        | (left >= 1.0)  # the closed left end is attained
        | ((sign > 0) & (right > 1.0 + tol))  # the open right end may approach 1
        | ((sign < 0) & (right < -tol))
    )
    if bad.any():
        piece = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"dynamics of action {action} leaves the state space [0, 1) on piece {piece} "
            f"[{function.breaks[piece]}, {function.breaks[piece + 1]}): value "
            f"{left[piece]} at its left end, limit {right[piece]} at its right end"
        )


@dataclass(frozen=True, eq=False)
class PiecewiseLinearMDP:
    """A deterministic MDP on [0, 1) with piecewise-linear dynamics and rewards (`sec:preliminary`).

    Args:
        dynamics_functions: one :class:`PiecewiseLinear` per action, each mapping [0, 1) into
            [0, 1) (jumps allowed, e.g. ``2s mod 1``).
        reward_functions: one :class:`PiecewiseLinear` per action (``r(s, a)``).
        horizon: number of decisions per episode (the finite horizon of the solver and env).
        gamma: discount factor in (0, 1].
        name: a label used in logs and figures.
    """

    dynamics_functions: tuple[PiecewiseLinear, ...]
    reward_functions: tuple[PiecewiseLinear, ...]
    horizon: int
    gamma: float = 1.0
    name: str = "piecewise_linear_mdp"
    _torch_cache: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        dynamics = tuple(self.dynamics_functions)
        rewards = tuple(self.reward_functions)
        if len(dynamics) == 0:
            raise ValueError("an MDP needs at least one action: dynamics_functions is empty")
        if len(dynamics) != len(rewards):
            raise ValueError(
                f"one dynamics and one reward function per action: got {len(dynamics)} dynamics "
                f"and {len(rewards)} reward functions"
            )
        for name, functions in (("dynamics_functions", dynamics), ("reward_functions", rewards)):
            for action, function in enumerate(functions):
                if not isinstance(function, PiecewiseLinear):
                    raise TypeError(
                        f"{name}[{action}] must be a PiecewiseLinear, got {type(function).__name__}"
                    )
        for action, function in enumerate(dynamics):
            _check_maps_into_unit_interval(action, function)
        if isinstance(self.horizon, bool) or not isinstance(self.horizon, (int, np.integer)):
            raise TypeError(f"horizon must be an int, got {self.horizon!r}")
        if self.horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {self.horizon}")
        if not (0.0 < float(self.gamma) <= 1.0):
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma}")
        object.__setattr__(self, "dynamics_functions", dynamics)
        object.__setattr__(self, "reward_functions", rewards)
        object.__setattr__(self, "horizon", int(self.horizon))
        object.__setattr__(self, "gamma", float(self.gamma))

    @property
    def num_actions(self) -> int:
        """Number of discrete actions ``|A|``."""
        return len(self.dynamics_functions)

    def __repr__(self) -> str:
        return (
            f"PiecewiseLinearMDP(name={self.name!r}, num_actions={self.num_actions}, "
            f"horizon={self.horizon}, gamma={self.gamma})"
        )

    # ------------------------------------------------------------------ batched torch functions
    def _stacked(self, which: str, device: torch.device, dtype: torch.dtype) -> tuple:
        """Per-action pieces padded to one length: breaks ``[A, P+1]``, values/slopes ``[A, P]``."""
        key = (which, device, dtype)
        if key not in self._torch_cache:
            functions = self.dynamics_functions if which == "dynamics" else self.reward_functions
            num_pieces = max(f.num_raw_pieces for f in functions)
            breaks = np.full((len(functions), num_pieces + 1), np.inf)
            values = np.zeros((len(functions), num_pieces))
            slopes = np.zeros((len(functions), num_pieces))
            for action, function in enumerate(functions):  # once per MDP, not per call
                n = function.num_raw_pieces
                breaks[action, : n + 1] = function.breaks
                breaks[action, n] = np.inf  # the last piece also covers s >= 1 (extrapolation)
                values[action, :n] = function.left_values
                slopes[action, :n] = function.slopes
            breaks[:, 0] = -np.inf  # the first piece also covers s < 0 (extrapolation)
            left_ends = np.where(np.isinf(breaks[:, :-1]), 0.0, breaks[:, :-1])
            left_ends[:, 0] = 0.0
            self._torch_cache[key] = tuple(
                torch.as_tensor(a, dtype=dtype, device=device)
                for a in (breaks, values, slopes, left_ends)
            )
        return self._torch_cache[key]

    def _action_index(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Integer actions ``[*B]`` from ``[*B]``, ``[*B, 1]`` or one-hot ``[*B, A]`` input."""
        batch_shape = obs.shape[:-1]
        if action.dtype == torch.bool or (
            action.is_floating_point() and action.shape == (*batch_shape, self.num_actions)
        ):
            if action.shape != (*batch_shape, self.num_actions):
                raise ValueError(
                    f"one-hot action must have shape {(*batch_shape, self.num_actions)}, "
                    f"got {tuple(action.shape)}"
                )
            if action.is_floating_point() and not (
                ((action == 0) | (action == 1)).all() and (action.sum(-1) == 1).all()
            ):  # NaN fails both comparisons, so this also rejects NaN entries
                raise ValueError(
                    "one-hot action must hold exactly one 1 and zeros elsewhere per element, "
                    f"got values in [{float(action.min())}, {float(action.max())}]"
                )
            return action.to(torch.long).argmax(-1)
        if action.is_floating_point():
            raise TypeError(
                f"actions must be integer indices (or one-hot), got dtype {action.dtype}"
            )
        if action.shape == (*batch_shape, 1):
            action = action.squeeze(-1)
        if action.shape != batch_shape:
            raise ValueError(
                f"action shape {tuple(action.shape)} does not match observation batch shape "
                f"{tuple(batch_shape)} (expected {tuple(batch_shape)} or {(*batch_shape, 1)})"
            )
        return action.long()

    def _evaluate(self, which: str, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        if obs.ndim == 0 or obs.shape[-1] < 1:
            raise ValueError(
                f"observation must have shape [..., 1] (state first), got {tuple(obs.shape)}"
            )
        if not obs.is_floating_point():
            raise TypeError(f"observation must be floating point, got {obs.dtype}")
        state = obs[..., :1]
        if not torch.isfinite(state).all():  # NaN/inf would index past the pieces
            bad = int((~torch.isfinite(state)).sum())
            raise ValueError(
                f"observation states must be finite, got {bad} NaN/inf of {state.numel()} "
                f"(observation shape {tuple(obs.shape)})"
            )
        if state.numel() and (state.min() < 0 or state.max() > 1):  # [0, 1]: 1 from rounding
            raise ValueError(
                f"observation states must lie in the state space [0, 1), got values in "
                f"[{float(state.min())}, {float(state.max())}]"
            )
        index = self._action_index(state, action)
        if index.numel() and (index.min() < 0 or index.max() >= self.num_actions):
            raise ValueError(
                f"actions must lie in [0, {self.num_actions - 1}], got values in "
                f"[{int(index.min())}, {int(index.max())}]"
            )
        breaks, values, slopes, left_ends = self._stacked(which, obs.device, obs.dtype)
        flat_state = state.reshape(-1, 1)
        flat_index = index.reshape(-1)
        piece = torch.searchsorted(breaks[flat_index], flat_state.contiguous(), right=True) - 1
        row = flat_index[:, None]
        out = values[row, piece] + slopes[row, piece] * (flat_state - left_ends[row, piece])
        return out.reshape(state.shape)

    def dynamics(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Batched ``f(s, a)`` (`def:MDP`): ``obs [..., 1]`` (or ``[..., d]``, state first).

        Returns the next state ``[..., 1]``, clamped into [0, 1) against rounding (the exact
        maps never leave it; the clamp only removes float rounding onto 1.0).
        """
        next_state = self._evaluate("dynamics", obs, action)
        upper = torch.nextafter(
            torch.ones((), dtype=obs.dtype, device=obs.device),
            torch.zeros((), dtype=obs.dtype, device=obs.device),
        )
        return next_state.clamp(0.0, upper)

    def reward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Batched ``r(s, a)``: ``obs [..., 1]``, ``action`` -> reward ``[..., 1]``."""
        return self._evaluate("reward", obs, action)

    def sample_initial_states(
        self,
        shape: Sequence[int],
        generator: torch.Generator | None = None,
        dtype: torch.dtype = torch.float64,
    ) -> torch.Tensor:
        """Draw ``s_1 ~ U(0, 1)`` (the initial distribution ``mu``), shape ``[*shape, 1]``."""
        device = generator.device if generator is not None else None
        return torch.rand((*shape, 1), generator=generator, dtype=dtype, device=device)


# ----------------------------------------------------------------------------------- factories
def _expressivity_reward(gamma: float, horizon_h: int) -> tuple[PiecewiseLinear, PiecewiseLinear]:
    """``r(s,0) = 1[1/2 <= s < 1]``, ``r(s,1) = r(s,0) - 2(gamma^{H-1} - gamma^H)`` (`def:MDP`)."""
    epsilon = 2.0 * (gamma ** (horizon_h - 1) - gamma**horizon_h)
    indicator = PiecewiseLinear(np.array([0.0, 0.5, 1.0]), np.array([0.0, 1.0]), np.zeros(2))
    return indicator, indicator + (-epsilon)


def _check_effective_horizon(H: int) -> None:
    if isinstance(H, bool) or not isinstance(H, (int, np.integer)):
        raise TypeError(f"effective horizon H must be an int, got {H!r}")
    if H <= 3:
        raise ValueError(f"effective horizon H must be > 3 (def:MDP assumes H > 3), got {H}")


def expressivity_mdp(H: int, horizon: int | None = None) -> PiecewiseLinearMDP:
    """`def:MDP`: ``f(s,0) = 2s mod 1``, ``f(s,1) = 2s + 2^-H mod 1``, ``gamma = 1 - 1/H``.

    The paper's MDP is infinite-horizon; ``horizon`` (default ``2H``, the truncation the paper
    uses to plot Q*) is the finite number of steps simulated/solved. The paper's middle piece
    of ``f(s,1)`` is closed on the right; at that single point ``2s + kappa - 1 = 1`` lies outside
    [0, 1), so we use the ``mod 1`` form (value 0 there), as the proof of `thm:optimal_pi` does.
    """
    _check_effective_horizon(H)
    gamma = 1.0 - 1.0 / H
    kappa = 2.0**-H
    shift_left = PiecewiseLinear.from_lines([0.0, 0.5, 1.0], [2.0, 2.0], [0.0, -1.0])
    shift_add = PiecewiseLinear.from_lines(
        [0.0, (1 - kappa) / 2, (2 - kappa) / 2, 1.0], [2.0, 2.0, 2.0], [kappa, kappa - 1, kappa - 2]
    )
    rewards = _expressivity_reward(gamma, H)
    return PiecewiseLinearMDP(
        (shift_left, shift_add), rewards, horizon or 2 * H, gamma, name=f"expressivity_H{H}"
    )


def lipschitz_expressivity_mdp(H: int, horizon: int | None = None) -> PiecewiseLinearMDP:
    """`def:ext-MDP`: five actions ``clip(2s + c)`` for ``c in {0, -1, kappa, kappa-1, kappa-2}``.

    ``clip`` maps part of [0, 1) onto the point 1, which is outside the state space [0, 1). State
    1 is bisimilar to state 0 (every bit is 0, reward 0; from 1 the actions reach {1, kappa}, from
    0 they reach {0, kappa}, with the same rewards), so we identify 1 with 0: values, returns and
    optimal actions are unchanged (checked against brute force with the true clip in the tests).
    """
    _check_effective_horizon(H)
    gamma = 1.0 - 1.0 / H
    kappa = 2.0**-H

    def clipped_line(offset: float) -> PiecewiseLinear:
        """``clip(2s + offset)`` on [0, 1), with the value 1 identified with state 0."""
        low = min(max(-offset / 2.0, 0.0), 1.0)  # 2s + offset >= 0 from here
        high = min(max((1.0 - offset) / 2.0, 0.0), 1.0)  # 2s + offset >= 1 from here
        breaks, slopes, intercepts = [0.0], [], []
        if low > 0.0:
            breaks.append(low)
            slopes.append(0.0)
            intercepts.append(0.0)
        if high > low:
            breaks.append(high)
            slopes.append(2.0)
            intercepts.append(offset)
        if high < 1.0:
            breaks.append(1.0)
            slopes.append(0.0)
            intercepts.append(0.0)  # clip value 1 == state 0
        breaks[-1] = 1.0
        return PiecewiseLinear.from_lines(breaks, slopes, intercepts)

    offsets = (0.0, -1.0, kappa, kappa - 1.0, kappa - 2.0)
    dynamics = tuple(clipped_line(offset) for offset in offsets)
    plain, costly = _expressivity_reward(gamma, H)
    return PiecewiseLinearMDP(
        dynamics,
        (plain, plain, costly, costly, costly),
        horizon or 2 * H,
        gamma,
        name=f"lipschitz_expressivity_H{H}",
    )


def _as_generator(seed: int | np.random.Generator) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be an int or a numpy.random.Generator, got {seed!r}")
    return np.random.default_rng(int(seed))


def _identity_rewards(num_actions: int) -> tuple[PiecewiseLinear, ...]:
    """``r(s, a) = s`` for every action (`sec:pseudo-random`)."""
    return tuple(PiecewiseLinear.identity() for _ in range(num_actions))


def rand_mdp(
    seed: int | np.random.Generator, horizon: int = 10, gamma: float = 1.0
) -> PiecewiseLinearMDP:
    """RAND (`sec:pseudo-random`): per action kinks ``x_1, x_2 ~ U(0,1)``, values ``~ U(0,1)``.

    Per action, in order: two kink positions, then the four values at ``0, x_1, x_2, 1``.
    Reward ``r(s, a) = s``, horizon 10, initial distribution U(0, 1). The paper does not state a
    discount for this finite-horizon experiment; we default to ``gamma = 1`` (undiscounted).
    """
    rng = _as_generator(seed)
    dynamics = []
    for _ in range(2):
        kinks = np.sort(rng.uniform(size=2))
        values = rng.uniform(size=4)
        dynamics.append(PiecewiseLinear.from_points(np.concatenate(([0.0], kinks, [1.0])), values))
    return PiecewiseLinearMDP(tuple(dynamics), _identity_rewards(2), horizon, gamma, name="rand")


def semi_rand_mdp(
    seed: int | np.random.Generator, horizon: int = 10, gamma: float = 1.0
) -> PiecewiseLinearMDP:
    """SEMI-RAND (`sec:pseudo-random`): kinks ``i/3``, values ``0.65 * 1[i even] + 0.35 U(0,1)``.

    Per action, in order: the four values at ``0, 1/3, 2/3, 1``. Reward ``r(s, a) = s``.
    """
    rng = _as_generator(seed)
    kinks = np.arange(4) / 3.0
    even = (np.arange(4) % 2 == 0).astype(np.float64)
    dynamics = tuple(
        PiecewiseLinear.from_points(kinks, 0.65 * even + 0.35 * rng.uniform(size=4))
        for _ in range(2)
    )
    return PiecewiseLinearMDP(dynamics, _identity_rewards(2), horizon, gamma, name="semi_rand")


def paper_semi_rand_mdp(horizon: int = 10, gamma: float = 1.0) -> PiecewiseLinearMDP:
    """The SEMI-RAND MDP listed in `app:implement_toy` (kinks 0.333 and 0.667, as printed)."""
    kinks = [0.0, 0.333, 0.667, 1.0]
    dynamics = (
        PiecewiseLinear.from_points(kinks, [0.690, 0.131, 0.907, 0.079]),
        PiecewiseLinear.from_points(kinks, [0.865, 0.134, 0.750, 0.053]),
    )
    return PiecewiseLinearMDP(
        dynamics, _identity_rewards(2), horizon, gamma, name="paper_semi_rand"
    )
