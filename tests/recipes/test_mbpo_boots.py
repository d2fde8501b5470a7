"""Smoke test of recipes/mbpo_boots.py: a tiny run with resume on the package trainer,
its checks and per-env presets."""

from __future__ import annotations

import math

import pytest

from tests.conftest import load_recipe
from tests.events import _scalars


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
    scalars = _scalars(run)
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
