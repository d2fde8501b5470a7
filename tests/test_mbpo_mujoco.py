"""MBPO on MuJoCo (`recipes/mbpo_boots.py`): its schedule, model buffer, mixed batches, and a
smoke run with resume on the package trainer."""

from __future__ import annotations

import math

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
from tests.conftest import load_recipe, transition_buffer
from tests.recipes.test_sac_boots import _scalars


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


def test_mbpo_boots_smoke_run_and_resume(tmp_path, capsys):
    recipe = load_recipe("mbpo_boots")
    run = tmp_path / "run"
    first = recipe.main(recipe.resolve_config(["preset=smoke", f"run_dir={run}"]))
    # 100 frames after the 100 random ones, 0.5 SAC updates per frame
    assert first["frames"] == 200 and first["updates"] == 50 and first["finite_losses"]
    (row,) = first["history"]
    assert math.isfinite(row["boots_return"]) and math.isfinite(row["model_val_mse"])
    assert "model_train_loss" not in row  # BOOTS plans with the round's model: no fit, no loss
    assert "nan" not in capsys.readouterr().out
    scalars = _scalars(run / "tb")
    assert scalars["mbpo/rollout_length"] == [150, 200]  # a round per 50-step interval
    assert {"model/val_mse", "mbpo/model_buffer_size", "eval/boots_return"} <= set(scalars)
    # the round's fit, once per round: the evaluation at 200 measured that same model
    assert scalars["model/val_mse"] == scalars["model/train_loss"] == [150, 200]
    assert {"train/q_value", "train/q_target"} <= set(scalars)
    second = recipe.main(
        recipe.resolve_config(["preset=smoke", f"run_dir={run}", "resume=true", "total_frames=300"])
    )
    assert second["start_frames"] == 200 and second["frames"] == 300 and second["updates"] == 100
    with pytest.raises(ValueError, match="model.kind must be 'ensemble'"):
        recipe.resolve_config(["model.kind=mlp"])
    with pytest.raises(ValueError, match="rollout_schedule is"):
        recipe.resolve_config(["mbpo.rollout_schedule=[1,2]"])
    humanoid = recipe.resolve_config(["env=humanoid"])
    assert humanoid.mbpo.model_train_interval == 1000 and humanoid.model.ensemble_hidden == 400
