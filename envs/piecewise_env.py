"""A batched TorchRL env for the paper's 1-D piecewise-linear MDPs (`def:MDP`, `sec:preliminary`).

:class:`PiecewiseLinearMDPEnv` steps a :class:`~boots_trl.envs.PiecewiseLinearMDP` for a whole
batch of states at once. It is stateless: the state lives in ``"observation"`` and the time step
in ``"step_count"`` of the tensordict, so a step depends on its input only (Markov in the
tensordict), and ``reset(td, set_state=True)`` starts deterministically from given states.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from boots_trl.envs.piecewise_mdp import PiecewiseLinearMDP
from boots_trl.keys import ACTION, DONE, OBSERVATION, REWARD, STEP_COUNT, TERMINATED, TRUNCATED

__all__ = ["PiecewiseLinearMDPEnv"]

_ALLOWED_DTYPES = (torch.float32, torch.float64)


def _as_batch_size(batch_size: int | Sequence[int] | torch.Size | None) -> torch.Size:
    if batch_size is None:
        return torch.Size([])
    if isinstance(batch_size, bool):
        raise TypeError(
            f"batch_size must be None, an int or a sequence of ints, got {batch_size!r}"
        )
    if isinstance(batch_size, int):
        batch_size = (batch_size,)
    try:
        dims = tuple(batch_size)
    except TypeError:
        raise TypeError(
            f"batch_size must be None, an int or a sequence of ints, got {batch_size!r}"
        ) from None
    if any(isinstance(d, bool) or not isinstance(d, int) or d < 1 for d in dims):
        raise ValueError(f"batch_size entries must be positive ints, got {batch_size!r}")
    return torch.Size(dims)


class PiecewiseLinearMDPEnv(EnvBase):
    """TorchRL env of a piecewise-linear MDP, vectorised over ``batch_size`` (`sec:preliminary`).

    One step from state ``s`` with action ``a`` gives reward ``r(s, a)`` (the reward of the
    current state and action, as in the paper) and next state ``f(s, a)`` (`def:MDP`). Episodes
    last ``mdp.horizon`` steps: ``done = truncated = (step_count == horizon)`` and
    ``terminated`` is always False, because the end of the horizon is a time-limit truncation,
    not a terminal state (value targets should still bootstrap there if the horizon is a
    truncation of an infinite-horizon MDP, e.g. `def:MDP`). Stepping past the horizon without
    a reset raises. Reset draws ``s ~ U(0, 1)`` from the env's own ``torch.Generator``.

    Keys (shapes with ``B = batch_size``):
        ``"observation"``: ``[*B, 1]`` the state, or ``[*B, 2]`` (state, ``t / horizon``) when
        ``time_feature``; ``Bounded(0, 1)``. ``"step_count"``: int64 ``[*B, 1]``, the time step
        ``t`` (read from the input in ``_step``; the env keeps no hidden state).
        ``"action"``: ``Categorical(n=mdp.num_actions, shape=B)``, int64 indices of shape
        ``[*B]``; ``[*B, 1]`` indices and bool (or 0/1 integer, if ``num_actions > 1``) one-hot
        ``[*B, num_actions]`` are accepted too. ``("next", "reward")``: ``[*B, 1]``.

    Resets: ``reset(TensorDict(observation=s, batch_size=B), set_state=True)`` starts from the
    given states ``s`` (``[*B, 1]`` or ``[*B, d]`` with the state first) at ``t = 0``
    (``step_count = 0`` and time feature 0). A partial reset (``"_reset"`` mask, as in
    auto-resets inside rollouts and collectors) returns fresh data for the whole batch; TorchRL
    (``_update_during_reset``) keeps the old entries where ``"_reset"`` is False.

    Args:
        mdp: the MDP to simulate.
        batch_size: ``None`` (unbatched), ``[N]`` or ``(N, M)``, ...
        time_feature: append ``t / horizon`` to the observation (makes a stationary policy
            able to represent the non-stationary optimal policy of a finite horizon).
        dtype: float dtype of observations and rewards (``torch.float32`` or ``torch.float64``).
        device: the env's device.
        seed: seed of the reset generator; ``None`` draws one from torch's global RNG.
    """

    batch_locked = True
    _supports_set_state = True

    def __init__(
        self,
        mdp: PiecewiseLinearMDP,
        batch_size: int | Sequence[int] | torch.Size | None = None,
        *,
        time_feature: bool = False,
        dtype: torch.dtype = torch.float32,
        device: torch.device | str | None = None,
        seed: int | None = None,
    ) -> None:
        if not isinstance(mdp, PiecewiseLinearMDP):
            raise TypeError(f"mdp must be a PiecewiseLinearMDP, got {type(mdp).__name__}")
        if dtype not in _ALLOWED_DTYPES:
            raise ValueError(f"dtype must be one of {_ALLOWED_DTYPES}, got {dtype}")
        if not isinstance(time_feature, bool):
            raise TypeError(f"time_feature must be a bool, got {time_feature!r}")
        super().__init__(device=device, batch_size=_as_batch_size(batch_size))
        self.mdp = mdp
        self.time_feature = time_feature
        self.state_dtype = dtype
        self.observation_dim = 2 if time_feature else 1
        self._make_specs()
        self._generator: torch.Generator | None = None
        self.set_seed(seed)

    def _make_specs(self) -> None:
        batch, device = self.batch_size, self.device
        self.observation_spec = Composite(
            {
                OBSERVATION: Bounded(
                    0.0,
                    1.0,
                    shape=(*batch, self.observation_dim),
                    dtype=self.state_dtype,
                    device=device,
                ),
                STEP_COUNT: Bounded(
                    0, self.mdp.horizon, shape=(*batch, 1), dtype=torch.int64, device=device
                ),
            },
            shape=batch,
            device=device,
        )
        self.action_spec = Categorical(
            n=self.mdp.num_actions, shape=batch, dtype=torch.int64, device=device
        )
        self.reward_spec = Unbounded(shape=(*batch, 1), dtype=self.state_dtype, device=device)
        flag = Categorical(2, shape=(*batch, 1), dtype=torch.bool, device=device)
        self.done_spec = Composite(
            {DONE: flag.clone(), TERMINATED: flag.clone(), TRUNCATED: flag.clone()},
            shape=batch,
            device=device,
        )

    # ------------------------------------------------------------------------------ helpers
    def _tensor_device(self) -> torch.device:
        return self.device if self.device is not None else torch.device("cpu")

    def _observation(self, state: torch.Tensor, step_count: torch.Tensor) -> torch.Tensor:
        """``[*B, 1]`` state (and ``t / horizon``) -> the ``"observation"`` entry."""
        if not self.time_feature:
            return state
        return torch.cat((state, step_count.to(state.dtype) / self.mdp.horizon), dim=-1)

    def _get(self, tensordict: TensorDictBase, key: str, where: str) -> torch.Tensor:
        value = tensordict.get(key, None)
        if value is None:
            raise KeyError(
                f"{where} needs the key {key!r} in the input tensordict; keys present: "
                f"{sorted(map(str, tensordict.keys(True, True)))}"
            )
        return value

    def _action_index(self, action: torch.Tensor) -> torch.Tensor:
        """Integer actions ``[*B]`` from ``[*B]``/``[*B, 1]`` indices or a ``[*B, A]`` one-hot."""
        batch, num_actions = tuple(self.batch_size), self.mdp.num_actions
        allowed = (
            f"int64 indices of shape {batch} or {(*batch, 1)}, or a bool one-hot of shape "
            f"{(*batch, num_actions)}"
        )
        if action.is_floating_point() or action.is_complex():
            raise TypeError(f"action must be {allowed}; got dtype {action.dtype}")
        one_hot_shape = (*batch, num_actions)
        if action.dtype == torch.bool or (num_actions > 1 and tuple(action.shape) == one_hot_shape):
            if tuple(action.shape) != one_hot_shape:
                raise ValueError(
                    f"one-hot action must have shape {one_hot_shape}, got {tuple(action.shape)}"
                )
            if not ((action == 0) | (action == 1)).all() or not (action.sum(-1) == 1).all():
                raise ValueError("one-hot action must have exactly one 1 (True) per element")
            return action.long().argmax(-1)
        if tuple(action.shape) == (*batch, 1):
            action = action.squeeze(-1)
        if tuple(action.shape) != batch:
            raise ValueError(f"action must be {allowed}; got shape {tuple(action.shape)}")
        if action.numel() and (action.min() < 0 or action.max() >= num_actions):
            raise ValueError(
                f"action must lie in [0, {num_actions - 1}] (num_actions={num_actions}), got "
                f"values in [{int(action.min())}, {int(action.max())}]"
            )
        return action.long()

    # ------------------------------------------------------------------------------ EnvBase
    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        observation = self._get(tensordict, OBSERVATION, "step")
        step_count = self._get(tensordict, STEP_COUNT, "step")
        action = self._action_index(self._get(tensordict, ACTION, "step"))
        if (step_count >= self.mdp.horizon).any():
            raise ValueError(
                f"step_count reached the horizon {self.mdp.horizon}: the episode is over "
                "(done); reset the env before stepping again"
            )
        state = observation[..., :1]
        reward = self.mdp.reward(state, action)
        next_state = self.mdp.dynamics(state, action)
        next_step_count = step_count + 1
        truncated = next_step_count >= self.mdp.horizon
        return TensorDict(
            {
                OBSERVATION: self._observation(next_state, next_step_count),
                STEP_COUNT: next_step_count,
                REWARD: reward,
                DONE: truncated.clone(),
                TERMINATED: torch.zeros_like(truncated),
                TRUNCATED: truncated,
            },
            batch_size=self.batch_size,
            device=self.device,
        )

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDictBase:
        batch, device = self.batch_size, self._tensor_device()
        if kwargs.get("set_state", False):
            if tensordict is None:
                raise KeyError(
                    f"reset(set_state=True) needs a tensordict with the key {OBSERVATION!r}"
                )
            state = self._given_states(self._get(tensordict, OBSERVATION, "reset(set_state=True)"))
        else:
            state = self.mdp.sample_initial_states(batch, self._generator, self.state_dtype)
            state = state.to(device)
        step_count = torch.zeros((*batch, 1), dtype=torch.int64, device=device)
        flag = torch.zeros((*batch, 1), dtype=torch.bool, device=device)
        return TensorDict(
            {
                OBSERVATION: self._observation(state, step_count),
                STEP_COUNT: step_count,
                DONE: flag,
                TERMINATED: flag.clone(),
                TRUNCATED: flag.clone(),
            },
            batch_size=batch,
            device=self.device,
        )

    def _given_states(self, observation: torch.Tensor) -> torch.Tensor:
        """Check states given to ``reset(set_state=True)``: ``[*B, d]``, state first, in [0, 1)."""
        batch = tuple(self.batch_size)
        if (
            not observation.is_floating_point()
            or observation.ndim != len(batch) + 1
            or tuple(observation.shape[:-1]) != batch
            or observation.shape[-1] < 1
        ):
            raise ValueError(
                f"reset(set_state=True): observation must be a float tensor of shape "
                f"{(*batch, 1)} (or {(*batch, self.observation_dim)}, state first), got "
                f"{observation.dtype} {tuple(observation.shape)}"
            )
        state = observation[..., :1].to(device=self._tensor_device(), dtype=self.state_dtype)
        if not torch.isfinite(state).all():
            bad = int((~torch.isfinite(state)).sum())
            raise ValueError(
                f"reset(set_state=True): states must be finite and lie in [0, 1), got {bad} "
                f"NaN/inf of {state.numel()}"
            )
        if state.numel() and (state.min() < 0 or state.max() >= 1):
            raise ValueError(
                f"reset(set_state=True): states must lie in [0, 1), got values in "
                f"[{float(state.min())}, {float(state.max())}]"
            )
        return state.clone()

    def _set_seed(self, seed: int | None) -> None:
        if seed is None:
            seed = int(torch.empty((), dtype=torch.int64).random_().item())
        self._generator = torch.Generator(device=self._tensor_device())
        self._generator.manual_seed(int(seed))
