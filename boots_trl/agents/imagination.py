"""Imagined rollouts in a learned model with the known reward (MBPO / SLBO, `app:implement_toy`)."""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from boots_trl import keys


def _observation(state: torch.Tensor, step: torch.Tensor, horizon: int, time_feature: bool):
    """``[*B, 1]`` state (and ``t / H``), as :class:`PiecewiseLinearMDPEnv` writes it."""
    if not time_feature:
        return state
    return torch.cat((state, step.to(state.dtype) / horizon), -1)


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
    virtual episodes. Time is carried in ``"step_count"`` so no rollout passes the horizon H:
    a step from ``t`` is valid only if ``t < H``, and ``("next", "terminated")`` is set at
    ``t + 1 = H`` (the horizon is terminal for the learner, as in ``horizon_as_terminal``).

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
    if length < 1:
        raise ValueError(f"rollout length must be >= 1, got {length}")
    if start.ndim != 1:
        raise ValueError(f"start must be a flat [N] tensordict, got batch size {start.batch_size}")
    state = start.get(keys.OBSERVATION)[..., :1]
    step = start.get(keys.STEP_COUNT)
    steps, masks = [], []
    with set_exploration_type(ExplorationType.RANDOM):
        for _ in range(length):
            td = TensorDict(
                {
                    keys.OBSERVATION: _observation(state, step, horizon, time_feature),
                    keys.STEP_COUNT: step,
                },
                batch_size=start.batch_size,
            )
            td = policy(td)
            action = td.get(keys.ACTION)
            next_state = model(td.get(keys.OBSERVATION), action)[..., : state.shape[-1]]
            next_state = next_state.to(state.dtype)
            next_step = step + 1
            next_obs = _observation(next_state, next_step, horizon, time_feature)
            end = next_step >= horizon
            td.set(
                keys.NEXT,
                TensorDict(
                    {
                        keys.OBSERVATION: next_obs,
                        keys.STEP_COUNT: next_step,
                        keys.REWARD: reward_fn(state, action).to(state.dtype),
                        keys.DONE: end,
                        keys.TERMINATED: end.clone(),
                        keys.TRUNCATED: torch.zeros_like(end),
                    },
                    batch_size=start.batch_size,
                ),
            )
            steps.append(td)
            masks.append(step[..., 0] < horizon)
            state, step = next_state, next_step.clamp(max=horizon)
    return torch.stack(steps, dim=1), torch.stack(masks, dim=1)
