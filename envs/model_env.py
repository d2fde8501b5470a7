"""A TorchRL env over a learned dynamics model (MBSAC's imagined rollouts, `alg:mbsac`).

``LearnedModelEnv`` is a batch-unlocked :class:`~torchrl.envs.ModelBasedEnvBase`: it steps any
batch of observations through ``model(obs, action) -> next_obs`` and scores them with the known
``reward_fn(obs, action, next_obs)`` and ``termination_fn(next_obs)`` of the MuJoCo envs. It
has no start-state distribution of its own: ``reset`` takes the start observations (e.g.
states sampled from the replay buffer) in its input tensordict, and an auto-reset inside
``rollout`` or a collector lets a finished imagined episode go on from where it ended.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.data import Categorical, Composite, TensorSpec, Unbounded
from torchrl.envs.model_based import ModelBasedEnvBase

from boots_trl import keys


class _ModelStep(torch.nn.Module):
    """``(obs, action) -> (next_obs, reward, terminated, done)`` with the known reward."""

    def __init__(self, model, reward_fn, termination_fn) -> None:
        super().__init__()
        self.model = model
        self.reward_fn = reward_fn
        self.termination_fn = termination_fn

    def forward(self, obs: torch.Tensor, action: torch.Tensor):
        next_obs = self.model(obs, action).to(obs.dtype)
        reward = self.reward_fn(obs, action, next_obs).to(obs.dtype)
        if self.termination_fn is None:
            terminated = torch.zeros_like(reward, dtype=torch.bool)
        else:
            terminated = self.termination_fn(next_obs).reshape(reward.shape).to(torch.bool)
        return next_obs, reward, terminated, terminated.clone()


class LearnedModelEnv(ModelBasedEnvBase):
    """Steps ``model`` on any batch; reward and termination from known functions.

    Args:
        model: ``(obs [*B, d], action [*B, m]) -> next_obs [*B, d]`` (e.g.
            :class:`~boots_trl.models.FixupDynamics`); its parameters are used live, so the
            env follows the model as it trains.
        reward_fn: ``(obs, action, next_obs) -> [*B, 1]`` (``boots_trl.envs.reward_fn(name)``).
        termination_fn: ``next_obs -> bool [*B, 1]``, or ``None`` for never (the authors'
            MBSAC: virtual transitions never terminate).
        action_spec: the real env's action spec without batch dims.
        obs_dim: observation size.

    ``reset(td)`` starts from ``td["observation"]``. Auto-resets (``rollout(...,
    break_when_any_done=False)``, collectors) cannot draw start states, so they clear the done
    flags of the finished elements and keep their last observation (see :meth:`maybe_reset`).
    """

    def __init__(
        self,
        model: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
        reward_fn: Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor],
        termination_fn: Callable[[torch.Tensor], torch.Tensor] | None,
        action_spec: TensorSpec,
        obs_dim: int,
        *,
        dtype: torch.dtype = torch.float32,
        device: torch.device | str = "cpu",
    ) -> None:
        if obs_dim < 1:
            raise ValueError(f"obs_dim must be >= 1, got {obs_dim}")
        world_model = TensorDictModule(
            _ModelStep(model, reward_fn, termination_fn),
            in_keys=[keys.OBSERVATION, keys.ACTION],
            out_keys=[keys.OBSERVATION, keys.REWARD, keys.TERMINATED, keys.DONE],
        )
        super().__init__(world_model, device=device, batch_size=torch.Size([]))
        self.observation_spec = Composite(
            {keys.OBSERVATION: Unbounded((obs_dim,), dtype=dtype, device=device)}
        )
        self.action_spec = action_spec.clone().to(device)
        self.reward_spec = Unbounded((1,), dtype=dtype, device=device)
        self.full_done_spec = Composite(
            {
                name: Categorical(2, (1,), dtype=torch.bool, device=device)
                for name in (keys.DONE, keys.TERMINATED)
            }
        )

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        if tensordict is None or keys.OBSERVATION not in tensordict.keys():
            raise ValueError(
                "LearnedModelEnv has no start-state distribution: reset it with a tensordict "
                f"holding the start {keys.OBSERVATION!r} (e.g. states from the replay buffer)"
            )
        out = tensordict.select(keys.OBSERVATION).clone()
        out.set(keys.DONE, torch.zeros((*out.batch_size, 1), dtype=torch.bool, device=out.device))
        out.set(keys.TERMINATED, out.get(keys.DONE).clone())
        return out

    def maybe_reset(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Auto-reset: finished elements go on from their last observation, done flags cleared.

        TorchRL's auto-reset passes ``_reset`` only (no observation) and there is no start
        distribution to draw from, so the imagined episode restarts where it ended. The steps
        recorded before (with their ``("next", "done")``) are untouched, so a caller that drops
        post-termination steps (:func:`~boots_trl.agents.imagine`) sees the same data as a loop
        that kept stepping.
        """
        if not self.any_done(tensordict):
            return tensordict
        for key in self.done_keys:
            tensordict.set(key, torch.zeros_like(tensordict.get(key)))
        return tensordict
