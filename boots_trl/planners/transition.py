"""One imagined transition, the BOOTS planner's only view of a model.

:class:`~boots_trl.planners.BootsPlanner` plans through one tensor function
``(obs [*S, D], action [*S, *A]) -> (next_obs, reward [*S, 1], done [*S, 1] or None)`` over
any batch ``S`` of imagined states. The adapters here build it:

- :class:`CallableTransition`: separate dynamics, reward and done callables (``from_env``);
  the dynamics may be a plain callable, a :class:`~boots_trl.models.WorldModel` or a
  TensorDict module.
- :class:`ModelEnvTransition`: one step of a TorchRL ``ModelBasedEnvBase`` (``from_model_env``),
  as TorchRL's ``CEMPlanner(env)`` plans: the env's world model gives the next state, the
  reward and the done flag.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import NestedKey, TensorDict
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase
from torchrl.envs.model_based import ModelBasedEnvBase

from boots_trl import keys
from boots_trl.keys import require_key
from boots_trl.models.base import WorldModel


def call_module(module: Callable, inputs: dict, out_key: object, who: str) -> torch.Tensor:
    """``module`` on the tensors of ``inputs``: a WorldModel's ``next_observation``, a
    TensorDict module (its ``out_key``), or a plain callable of the tensors in order."""
    if isinstance(module, WorldModel):  # the tensor form: no tensordict to build
        return module.next_observation(*inputs.values())
    if isinstance(module, TensorDictModuleBase):
        batch = next(iter(inputs.values())).shape[:-1]
        return require_key(module(TensorDict(inputs, batch_size=batch)), out_key, f"{who}'s output")
    return module(*inputs.values())


def check_next_observation(next_obs: torch.Tensor, obs: torch.Tensor) -> None:
    """A model's next observation must have the observation's shape (ValueError otherwise)."""
    if next_obs.shape != obs.shape:
        raise ValueError(
            f"dynamics returned shape {tuple(next_obs.shape)} for observations of shape "
            f"{tuple(obs.shape)}; they must match"
        )


class CallableTransition:
    """``(obs, action) -> (next_obs, reward, done)`` from a dynamics model, a reward function
    ``(obs, action, next_obs) -> [..., 1]`` and an optional done function of the same
    arguments (``None``: never terminates, ``done`` is returned as ``None``).

    ``observation_key`` / ``action_key`` / ``next_observation_key``: what a TensorDict-module
    dynamics reads and writes."""

    def __init__(
        self,
        dynamics: Callable,
        reward: Callable,
        done: Callable | None = None,
        *,
        observation_key: NestedKey = keys.OBSERVATION,
        action_key: NestedKey = keys.ACTION,
        next_observation_key: NestedKey = (keys.NEXT, keys.OBSERVATION),
    ) -> None:
        if isinstance(dynamics, EnvBase):
            raise TypeError(
                f"dynamics is a TorchRL env ({type(dynamics).__name__}); to plan through a "
                "model env use BootsPlanner.from_model_env(model_env, qvalue, ...)"
            )
        if dynamics is None or reward is None:
            raise TypeError(
                "CallableTransition needs dynamics and reward callables, got "
                f"dynamics={type(dynamics).__name__}, reward={type(reward).__name__}"
            )
        self.dynamics, self.reward, self.done = dynamics, reward, done
        self.observation_key, self.action_key = observation_key, action_key
        self.next_observation_key = next_observation_key

    def __call__(
        self, observation: torch.Tensor, action: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        inputs = {self.observation_key: observation, self.action_key: action}
        next_obs = call_module(self.dynamics, inputs, self.next_observation_key, "dynamics")
        check_next_observation(next_obs, observation)  # before the reward reads it
        reward = self.reward(observation, action, next_obs)
        done = None if self.done is None else self.done(observation, action, next_obs)
        return next_obs, reward, done


def _key_list(keys_: object) -> list[str]:
    return sorted(map(str, keys_))


class ModelEnvTransition:
    """``(obs, action) -> (next_obs, reward, done)`` by one step of a ``ModelBasedEnvBase``.

    Calls the env's public ``step`` and reads what it writes under ``"next"``. The env's state
    must be its observation: other state entries (e.g. a latent of a Dreamer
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

    def __call__(
        self, observation: torch.Tensor, action: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``next_obs [*S, D]``, ``reward [*S, 1]`` and bool ``done [*S, 1]``."""
        batch = observation.shape[:-1]
        td = TensorDict(
            {self.observation_key: observation, self.action_key: action}, batch_size=batch
        )
        out = self.env.step(td).get("next")
        next_obs = require_key(out, self.observation_key, "the model env's step output")
        reward = require_key(out, self.reward_key, "the model env's step output")
        done = out.get(self.done_key, None)
        if done is None:
            done = torch.zeros(reward.shape, dtype=torch.bool, device=reward.device)
        return next_obs, reward, done
