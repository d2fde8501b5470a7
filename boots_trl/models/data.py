"""The transitions a dynamics model trains on: read from a replay buffer, split for holdout."""

from __future__ import annotations

import torch
from torchrl.data import ReplayBuffer

from boots_trl import keys
from boots_trl.models.base import NormalizedDeltaDynamics


def _is_validation(index: torch.Tensor, fraction: float) -> torch.Tensor:
    """A fixed hash split of storage indices (stable as the buffer grows)."""
    if fraction <= 0:
        return torch.zeros_like(index, dtype=torch.bool)
    return ((index * 2654435761) % 1000) < int(round(1000 * fraction))


def replay_transitions(
    model: NormalizedDeltaDynamics,
    replay_buffer: ReplayBuffer,
    observation_key: str = keys.OBSERVATION,
    action_key: str = keys.ACTION,
    next_observation_key: tuple[str, str] = (keys.NEXT, keys.OBSERVATION),
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The buffer's ``(obs, action, next_obs)``; the model's normalizers first absorb the
    transitions added since the last call (all of them when the buffer has not wrapped)."""
    size = len(replay_buffer)
    if size < 2:
        raise ValueError(f"the replay buffer holds {size} transitions; need at least 2")
    data = replay_buffer.storage[:size]
    for key in (observation_key, action_key, next_observation_key):
        if key not in data.keys(True, True):
            raise KeyError(f"replay data lacks {key!r}; keys: {list(data.keys(True, True))}")
    obs = data.get(observation_key)
    action = data.get(action_key)
    next_obs = data.get(next_observation_key)
    seen = int(model.num_seen)
    if seen < size:
        model.update_normalizers(obs[seen:], action[seen:], next_obs[seen:])
        model.num_seen.fill_(size)
    return obs, action, next_obs


def holdout_split(size: int, fraction: float) -> tuple[torch.Tensor, torch.Tensor]:
    """``(train, held-out)`` storage indices: a fixed hash split, stable as the buffer grows."""
    index = torch.arange(size)
    val_mask = _is_validation(index, fraction)
    if val_mask.all() or not val_mask.any():
        val_mask = index == 0 if fraction > 0 else val_mask
    return index[~val_mask], index[val_mask]
