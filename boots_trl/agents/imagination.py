"""Imagined rollouts: a stochastic policy played through a model env from given start states.

:func:`model_rollout` is the one implementation (TorchRL's ``env.rollout`` from the given
starts, no reset and no early stop), used by MBSAC and MBPO on MuJoCo
(:func:`~boots_trl.agents.mbsac.imagine`, `alg:mbsac`) and by the toy MBPO / SLBO
(:func:`imagine_rollouts`, `app:implement_toy`) through :class:`ToyModelEnv`.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs.model_based import ModelBasedEnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from boots_trl import keys


@torch.no_grad()
def model_rollout(
    model_env: ModelBasedEnvBase,
    policy: TensorDictModuleBase,
    start: TensorDictBase,
    length: int,
) -> TensorDictBase:
    """``[N, length]``: ``length`` steps of ``policy`` (sampled) through ``model_env`` from
    the states of ``start`` (``[N]``, what ``model_env.reset`` takes), in TorchRL's rollout
    layout (root and ``"next"`` entries).

    No initial reset and no early stop: an element that is done goes on from its last state
    (the model env's ``maybe_reset``); callers drop what they do not want (steps after an
    imagined termination, steps past a horizon) from the done flags."""
    if length < 1:
        raise ValueError(f"rollout length must be >= 1, got {length}")
    with set_exploration_type(ExplorationType.RANDOM):
        return model_env.rollout(
            length,
            policy,
            auto_reset=False,
            tensordict=model_env.reset(start),
            break_when_any_done=False,
        )


def _observation(state: torch.Tensor, step: torch.Tensor, horizon: int, time_feature: bool):
    """``[*B, 1]`` state (and ``t / H``), as :class:`PiecewiseLinearMDPEnv` writes it."""
    if not time_feature:
        return state
    return torch.cat((state, step.to(state.dtype) / horizon), -1)


class _ToyStep(torch.nn.Module):
    """``(obs, step_count, action) -> (next_obs, next step_count, reward, done flags)``."""

    def __init__(self, model, reward_fn, horizon: int, time_feature: bool) -> None:
        super().__init__()
        self.model, self.reward_fn = model, reward_fn
        self.horizon, self.time_feature = horizon, time_feature

    def forward(self, obs: torch.Tensor, step: torch.Tensor, action: torch.Tensor):
        state = obs[..., :1]
        next_state = self.model(obs, action)[..., : state.shape[-1]].to(state.dtype)
        next_step = step + 1
        end = next_step >= self.horizon
        next_obs = _observation(next_state, next_step, self.horizon, self.time_feature)
        reward = self.reward_fn(state, action).to(state.dtype)
        return next_obs, next_step, reward, end, end.clone(), torch.zeros_like(end)


class ToyModelEnv(ModelBasedEnvBase):
    """The learned 1-D MDP as a batch-unlocked model env: ``s' = f_hat(s, a)``, the known
    ``r(s, a)``, time in ``"step_count"``; ``("next", "terminated")`` (and ``"done"``) at
    ``t + 1 >= H``, the horizon being terminal for the learner (``horizon_as_terminal``).

    ``reset(td)`` starts from ``td``'s ``"observation"`` and ``"step_count"``; a finished
    element goes on stepping (its clock past ``H``), so a rollout keeps its ``[N, k]``
    shape and the caller masks those steps (:func:`imagine_rollouts`)."""

    def __init__(
        self,
        model: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
        reward_fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
        horizon: int,
        *,
        time_feature: bool = False,
        dtype: torch.dtype = torch.float32,
        device: torch.device | str = "cpu",
    ) -> None:
        world_model = TensorDictModule(
            _ToyStep(model, reward_fn, horizon, time_feature),
            in_keys=[keys.OBSERVATION, keys.STEP_COUNT, keys.ACTION],
            out_keys=[
                keys.OBSERVATION, keys.STEP_COUNT, keys.REWARD, keys.DONE, keys.TERMINATED,
                keys.TRUNCATED,
            ],
        )  # fmt: skip
        super().__init__(world_model, device=device, batch_size=torch.Size([]))
        self.observation_spec = Composite(
            {
                keys.OBSERVATION: Unbounded((1 + int(time_feature),), dtype=dtype, device=device),
                keys.STEP_COUNT: Unbounded((1,), dtype=torch.int64, device=device),
            }
        )
        self.action_spec = Unbounded((), dtype=torch.int64, device=device)  # an action index
        self.reward_spec = Unbounded((1,), dtype=dtype, device=device)
        flag = Categorical(2, (1,), dtype=torch.bool, device=device)
        self.full_done_spec = Composite(
            {name: flag.clone() for name in (keys.DONE, keys.TERMINATED, keys.TRUNCATED)}
        )

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        if tensordict is None or keys.OBSERVATION not in tensordict.keys():
            raise ValueError(
                "ToyModelEnv has no start-state distribution: reset it with a tensordict "
                f"holding the start {keys.OBSERVATION!r} and {keys.STEP_COUNT!r}"
            )
        out = tensordict.select(keys.OBSERVATION, keys.STEP_COUNT).clone()
        flag = torch.zeros((*out.batch_size, 1), dtype=torch.bool, device=out.device)
        for name in (keys.DONE, keys.TERMINATED, keys.TRUNCATED):
            out.set(name, flag.clone())
        return out

    def maybe_reset(self, tensordict: TensorDictBase) -> TensorDictBase:
        """No start states to draw: a finished element goes on, its done flags cleared (the
        recorded ``("next", "done")`` stays as it was)."""
        for key in self.done_keys:
            tensordict.set(key, torch.zeros_like(tensordict.get(key)))
        return tensordict


@torch.no_grad()
def imagine_rollouts(
    model: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    reward_fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    policy: TensorDictModuleBase,
    start: TensorDictBase,
    length: int,
    horizon: int,
    *,
    time_feature: bool = False,
) -> tuple[TensorDictBase, torch.Tensor]:
    """``length`` steps of ``s' = f_hat(s, a)``, ``r = r(s, a)``, ``a ~ pi(. | s)`` from ``start``.

    MBPO's "k-step model rollout starting from s_t" (Janner et al. 2019, Alg. 2) and SLBO's
    virtual episodes: :func:`model_rollout` through a :class:`ToyModelEnv`. Time is carried
    in ``"step_count"`` so no rollout passes the horizon H: a step from ``t`` is valid only if
    ``t < H``, and ``("next", "terminated")`` is set at ``t + 1 = H``.

    Args:
        model: ``(observation [N, d], action [N]) -> next state [N, 1]`` (e.g. the clamped
            :class:`~boots_trl.models.ToyDynamicsModel`).
        reward_fn: the known reward ``(state [N, 1], action [N]) -> [N, 1]`` (``mdp.reward``).
        policy: a TensorDict actor reading ``"observation"`` and writing ``"action"`` (sampled).
        start: ``[N]`` tensordict with ``"observation"`` ``[N, d]`` and ``"step_count"`` ``[N, 1]``.
        length: rollout length ``k >= 1``.
        horizon: the episode horizon H.
        time_feature: observations carry ``t / H`` as a second entry.

    Returns:
        The ``[N, k]`` rollout (TorchRL layout: root and ``"next"`` entries) and its validity
        mask ``[N, k]`` (False for steps at or past the horizon; select ``rollout[valid]``).
    """
    if start.ndim != 1:
        raise ValueError(f"start must be a flat [N] tensordict, got batch size {start.batch_size}")
    observation = start.get(keys.OBSERVATION)
    env = ToyModelEnv(
        model, reward_fn, horizon, time_feature=time_feature, dtype=observation.dtype,
        device=observation.device,
    )  # fmt: skip
    begin = TensorDict(
        {keys.OBSERVATION: observation, keys.STEP_COUNT: start.get(keys.STEP_COUNT)},
        batch_size=start.batch_size,
    )
    rollout = model_rollout(env, policy, begin, length)
    return rollout, rollout.get(keys.STEP_COUNT)[..., 0] < horizon
