"""One imagined transition through a TorchRL model env, as the BOOTS planner's step function.

TorchRL's ``CEMPlanner(env)`` plans through any ``ModelBasedEnvBase``: the env's world model
gives the next state, the reward and the done flag. :class:`ModelEnvTransition` offers the
same to :class:`~boots_trl.planners.BootsPlanner` (see ``BootsPlanner.from_model_env``) as a
tensor function ``(obs [*S, D], action [*S, *A]) -> (next_obs, reward [*S, 1], done [*S, 1])``
over any batch ``S`` of imagined states: one tensordict per call, one ``env._step``.
"""

from __future__ import annotations

import torch
from tensordict import NestedKey, TensorDict, TensorDictBase
from torchrl.envs.model_based import ModelBasedEnvBase

from boots_trl import keys


def _key_list(keys_: object) -> list[str]:
    return sorted(map(str, keys_))


class ModelEnvTransition:
    """``(obs, action) -> (next_obs, reward, done)`` by one step of a ``ModelBasedEnvBase``.

    Calls the env's ``_step`` (its world model, without ``step``'s checks and wrapping into
    ``"next"``): both give identical tensors, ``_step`` is a little cheaper (Fixup 200 x 2 on
    HalfCheetah shapes, one thread: 0.99 vs 1.03 ms at 50 states, 217 vs 220 ms at 64 x 500).
    The env's state must be its observation: other state entries (e.g. a latent of a Dreamer
    world model) are not carried between imagined steps.

    Args:
        env: the model env (batch-unlocked, e.g. :class:`~boots_trl.envs.LearnedModelEnv`).
        observation_key, action_key: the keys the world model reads and writes.
        reward_key: defaults to the env's ``reward_key``.
        done_key: the flag that stops an imagined branch (later rewards and the terminal Q
            count zero); defaults to ``"terminated"`` when the env has it (a time-limit
            truncation still bootstraps), else ``"done"``; a world model that writes neither
            never terminates.
    """

    def __init__(
        self,
        env: ModelBasedEnvBase,
        *,
        observation_key: NestedKey = keys.OBSERVATION,
        action_key: NestedKey = keys.ACTION,
        reward_key: NestedKey | None = None,
        done_key: NestedKey | None = None,
    ) -> None:
        if not isinstance(env, ModelBasedEnvBase):
            raise TypeError(
                f"env must be a torchrl.envs.ModelBasedEnvBase (a model env such as "
                f"boots_trl.envs.LearnedModelEnv), got {type(env).__name__}; for a real env "
                "use BootsPlanner.from_env(env, dynamics, reward, qvalue, ...)"
            )
        observation_keys = env.observation_spec.keys(True, True)
        if observation_key not in observation_keys:
            raise KeyError(
                f"the model env has no observation {observation_key!r}; its observation keys: "
                f"{_key_list(observation_keys)}"
            )
        if action_key not in env.full_action_spec.keys(True, True):
            raise KeyError(
                f"the model env has no action {action_key!r}; its action keys: "
                f"{_key_list(env.full_action_spec.keys(True, True))}"
            )
        if reward_key is None:
            reward_key = env.reward_key
        if done_key is None:
            done_key = keys.TERMINATED if keys.TERMINATED in env.done_keys else keys.DONE
        self.env = env
        self.observation_key, self.action_key = observation_key, action_key
        self.reward_key, self.done_key = reward_key, done_key

    def _read(self, out: TensorDictBase, key: NestedKey, what: str) -> torch.Tensor:
        value = out.get(key, None)
        if value is None:
            present = _key_list(out.keys(True, True))
            raise KeyError(f"the model env's step wrote no {what} {key!r}; keys written: {present}")
        return value

    def __call__(
        self, observation: torch.Tensor, action: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``next_obs [*S, D]``, ``reward [*S, 1]`` and bool ``done [*S, 1]``."""
        batch = observation.shape[:-1]
        td = TensorDict(
            {self.observation_key: observation, self.action_key: action}, batch_size=batch
        )
        out = self.env._step(td)
        next_obs = self._read(out, self.observation_key, "observation")
        reward = self._read(out, self.reward_key, "reward")
        done = out.get(self.done_key, None)
        if done is None:
            done = torch.zeros(reward.shape, dtype=torch.bool, device=reward.device)
        return next_obs, reward, done
