"""The world-model interface of boots_trl and the normalized-delta model (`alg:boots` step 3).

:class:`WorldModel` is the one interface of every dynamics model ``f(s, a) -> s'`` in the
library: the learned models (:class:`NormalizedDeltaDynamics` and its subclasses), the toy
model (:class:`~boots_trl.models.ToyDynamicsModel`) and the MuJoCo oracle
(:class:`~boots_trl.envs.OracleDynamics`). It is a TensorDict module (``in_keys =
["observation", "action"]``, ``out_keys = [("next", "observation")]``) that can also be called
with tensors; :meth:`WorldModel.next_observation` is the tensor form every model shares.

This module holds no concrete network, so ``dynamics.py`` and ``fixup.py`` both import from it
and never from each other in a cycle.
"""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from boots_trl import keys
from boots_trl.keys import require_key


class WorldModel(TensorDictModuleBase):
    """A dynamics model ``(s, a) -> s'`` with a TensorDict and a tensor call.

    ``model(td)`` reads ``"observation"`` and ``"action"``, writes ``("next", "observation")``
    and returns ``td``; ``model(obs, action)`` returns the next observation (subclasses may
    return more, see :class:`~boots_trl.envs.OracleDynamics`). :meth:`next_observation` always
    returns only the next observation ``[*B, d]``. Keys can be renamed with :meth:`set_keys`.

    TensorDict's base class adds no wrapper around ``forward`` (it only rewrites class-level
    ``in_keys``/``out_keys`` and filters outputs after ``select_out_keys``), so the tensor call
    costs what the model costs: no TensorDict is built for it.
    """

    def __init__(self) -> None:
        super().__init__()
        self.observation_key: Any = keys.OBSERVATION
        self.action_key: Any = keys.ACTION
        self.next_observation_key: Any = (keys.NEXT, keys.OBSERVATION)
        self.in_keys = [self.observation_key, self.action_key]
        self.out_keys = [self.next_observation_key]

    def set_keys(
        self,
        *,
        observation: Any = None,
        action: Any = None,
        next_observation: Any = None,
    ) -> WorldModel:
        """Rename the keys of the TensorDict call (``None`` keeps a key); returns ``self``."""
        if observation is not None:
            self.observation_key = observation
        if action is not None:
            self.action_key = action
        if next_observation is not None:
            self.next_observation_key = next_observation
        self.in_keys = [self.observation_key, self.action_key]
        self.out_keys = [self.next_observation_key]
        return self

    def next_observation(
        self, observation: torch.Tensor, action: torch.Tensor, **kwargs: Any
    ) -> torch.Tensor:
        """The predicted next observation for ``observation [*B, d]`` and ``action``."""
        raise NotImplementedError(
            f"{type(self).__name__} must implement next_observation(observation, action)"
        )

    def forward(
        self,
        observation: TensorDictBase | torch.Tensor,
        action: torch.Tensor | None = None,
        **kwargs: Any,
    ) -> Any:
        """``forward(td) -> td`` (writes ``("next", "observation")``) or
        ``forward(obs, action) -> next_obs``."""
        if isinstance(observation, TensorDictBase):
            if action is not None or kwargs:
                raise TypeError(
                    f"{type(self).__name__} called with a tensordict takes no other arguments, "
                    f"got action={type(action).__name__} and kwargs {sorted(kwargs)}"
                )
            return self._forward_tensordict(observation)
        if action is None:
            raise TypeError(
                f"{type(self).__name__} takes a tensordict or the tensors (observation, action); "
                "got no action"
            )
        return self.next_observation(observation, action, **kwargs)

    def _forward_tensordict(self, tensordict: TensorDictBase) -> TensorDictBase:
        where = f"{type(self).__name__}'s input"
        obs = require_key(tensordict, self.observation_key, where)
        action = require_key(tensordict, self.action_key, where)
        tensordict.set(self.next_observation_key, self.next_observation(obs, action))
        return tensordict


class RunningNormalizer(torch.nn.Module):
    """Running mean / population std of ``[*B, d]`` data (Chan et al.'s batched Welford)."""

    def __init__(self, dim: int, eps: float = 1e-6) -> None:
        super().__init__()
        if dim < 1:
            raise ValueError(f"dim must be >= 1, got {dim}")
        self.eps = eps
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))
        self.register_buffer("mean", torch.zeros(dim, dtype=torch.float64))
        self.register_buffer("m2", torch.zeros(dim, dtype=torch.float64))

    @torch.no_grad()
    def update(self, data: torch.Tensor) -> None:
        """Fold ``data [*B, d]`` into the statistics (float64 accumulators)."""
        if data.shape[-1] != self.mean.shape[-1]:
            raise ValueError(
                f"data has last dim {data.shape[-1]}, normalizer expects {self.mean.shape[-1]}"
            )
        data = data.reshape(-1, data.shape[-1]).to(torch.float64)
        if data.shape[0] == 0:
            return
        n = float(data.shape[0])
        batch_mean = data.mean(0)
        batch_m2 = ((data - batch_mean) ** 2).sum(0)
        total = self.count + n
        delta = batch_mean - self.mean
        self.mean += delta * (n / total)
        self.m2 += batch_m2 + delta**2 * (self.count * n / total)
        self.count.fill_(total)

    @property
    def std(self) -> torch.Tensor:
        """Population std (1 before any data), floored at ``eps``; branch-free, so a compiled
        planner traces through it in one graph."""
        std = (self.m2 / self.count.clamp_min(1.0)).sqrt().clamp_min(self.eps)
        return torch.where(self.count > 0, std, torch.ones_like(std))

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        """``(x - mean) / std`` in ``x``'s dtype."""
        return (x - self.mean.to(x.dtype)) / self.std.to(x.dtype)

    def denormalize(self, z: torch.Tensor) -> torch.Tensor:
        """``mean + std * z`` in ``z``'s dtype."""
        return self.mean.to(z.dtype) + self.std.to(z.dtype) * z


class NormalizedDeltaDynamics(WorldModel):
    """``(obs [*B, d], action [*B, m]) -> next_obs [*B, d]`` via ``net``'s normalized delta.

    ``s' = s + mean_d + std_d * net([norm(s), norm(a)])`` (``clip(a, -1, 1)`` instead of
    ``norm(a)`` when ``normalize_action=False``, as the authors' MBSAC model).
    """

    def __init__(
        self, obs_dim: int, action_dim: int, net: torch.nn.Module, normalize_action: bool = True
    ) -> None:
        super().__init__()
        self.obs_dim, self.action_dim = obs_dim, action_dim
        self.net = net
        self.normalize_action = normalize_action
        self.obs_norm = RunningNormalizer(obs_dim)
        self.action_norm = RunningNormalizer(action_dim)
        self.delta_norm = RunningNormalizer(obs_dim)
        self.register_buffer("num_seen", torch.zeros((), dtype=torch.int64))

    def update_normalizers(
        self, obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor
    ) -> None:
        """Fold a batch of transitions into the three normalizers."""
        self.obs_norm.update(obs)
        self.action_norm.update(action)
        self.delta_norm.update(next_obs - obs)

    def predict_normalized_delta(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """The network output: the normalized delta ``(s' - s - mean_d) / std_d``."""
        action_in = (
            self.action_norm.normalize(action) if self.normalize_action else action.clamp(-1, 1)
        )
        return self.net(torch.cat([self.obs_norm.normalize(obs), action_in], -1))

    def next_observation(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Predicted next observation ``[*B, d]``."""
        if observation.shape[-1] != self.obs_dim or action.shape[-1] != self.action_dim:
            raise ValueError(
                f"expected obs [..., {self.obs_dim}] and action [..., {self.action_dim}], got "
                f"{tuple(observation.shape)} and {tuple(action.shape)}"
            )
        delta = self.predict_normalized_delta(observation, action)
        return observation + self.delta_norm.denormalize(delta)
