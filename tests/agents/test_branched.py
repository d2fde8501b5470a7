"""MBPO's branched rollouts (`boots_trl/agents/branched.py`): the rollout-length
schedule, the model buffer, mixed batches."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, ReplayBuffer

from boots_trl.agents.branched import (
    BranchedRolloutConfig,
    mixed_batch,
    model_buffer_capacity,
    resize_model_buffer,
    rollout_length,
)
from tests.conftest import transition_buffer


def _mbpo_length(schedule, epoch):
    """MBPO's own formula (mbpo/algorithms/mbpo.py, _set_rollout_length)."""
    min_epoch, max_epoch, min_length, max_length = schedule
    dx = (epoch - min_epoch) / (max_epoch - min_epoch)
    return int(min(max(min_length + dx * (max_length - min_length), min_length), max_length))


@pytest.mark.parametrize("schedule", [(20, 150, 1, 1), (20, 150, 1, 15), (20, 300, 1, 20)])
def test_rollout_length_follows_mbpo_schedule(schedule):
    for epoch in range(0, 400, 7):
        assert rollout_length(schedule, epoch) == _mbpo_length(schedule, epoch), epoch
    assert (
        rollout_length(schedule, 0) == schedule[2] and rollout_length(schedule, 999) == schedule[3]
    )


def test_model_buffer_holds_the_retained_epochs_of_rollouts():
    cheetah = BranchedRolloutConfig()  # 100k starts x 4 rounds per epoch x length 1
    assert model_buffer_capacity(cheetah, 1) == 400_000
    humanoid = BranchedRolloutConfig(model_train_interval=1000, model_retain_epochs=5)
    assert model_buffer_capacity(humanoid, 20) == 100_000 * 20 * 1 * 5
    small = ReplayBuffer(storage=LazyTensorStorage(8))
    small.extend(TensorDict({"x": torch.arange(8.0)}, [8]))
    resized = resize_model_buffer(small, 5)  # keeps the newest transitions
    assert resized.storage.max_size == 5 and resized.storage[:5]["x"].tolist() == [3, 4, 5, 6, 7]


def _buffer(offset: float, size: int = 500) -> ReplayBuffer:
    return transition_buffer(torch.full((size, 2), offset), 1, torch.zeros(size, 2))


def test_mixed_batches_take_the_real_ratio_from_real_data():
    real, model = _buffer(1.0), _buffer(-1.0)
    batch = mixed_batch(real, model, 256, 0.05)
    assert batch.shape == (256,) and int((batch["observation"][:, 0] > 0).sum()) == 13
    only_real = mixed_batch(real, ReplayBuffer(storage=LazyTensorStorage(10)), 64, 0.05)
    assert bool((only_real["observation"] > 0).all())  # no model data yet: real only
