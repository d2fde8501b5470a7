"""Smoke tests of recipes/mbsac_boots.py on a tiny budget: checkpoint, resume, presets."""

from __future__ import annotations

import json
import math

import pytest

from tests.conftest import load_recipe
from tests.events import _hparams, _scalars


def test_mbsac_boots_smoke_checkpoint_and_resume(tmp_path):
    recipe = load_recipe("mbsac_boots")
    run = tmp_path / "run"
    first = recipe.main(recipe.resolve_config(["preset=smoke", f"run_dir={run}"]))
    # 100 frames after the 100 random ones at 0.5 MBSAC updates per frame
    assert first["frames"] == 200 and first["updates"] == 50 and first["finite_losses"]
    (row,) = first["history"]
    assert math.isfinite(row["boots_return"]) and math.isfinite(row["model_val_mse"])
    config = json.loads((run / "config.json").read_text())
    assert config["recipe"] == "mbsac_boots" and config["config"]["model"]["kind"] == "fixup"
    assert config["config"]["sac"]["fixed_alpha"] and config["config"]["model"]["loss"] == "rms"

    second = recipe.main(
        recipe.resolve_config(["preset=smoke", f"run_dir={run}", "total_frames=300", "resume=true"])
    )
    assert second["resumed"] and second["start_frames"] == 200 and second["frames"] == 300
    assert second["updates"] == 100 and second["replay_size"] == 300
    scalars = _scalars(run)
    assert scalars["model/train_loss"] == [100]  # pretraining ran once, not again on resume
    assert scalars["model/val_mse"] == [100, 200]  # pretraining, then the evaluation
    expected = {"eval/policy_return", "eval/boots_return", "loss/qvalue", "planner/ms_per_action"}
    assert expected | {"train/q_value", "train/q_target"} <= set(scalars)
    # MBSAC's own, once per collected batch after the warm-up: the model's loss, the imagined
    # transitions' mean reward (both from the batch's last update)
    assert scalars["loss/model"] == scalars["train/virtual_reward"] == scalars["loss/qvalue"]
    params, metrics = _hparams(run)
    assert params["recipe"] == "mbsac_boots" and params["model.kind"] == "fixup"
    assert params["mbsac.policy_updates_per_step"] == 0.5 and "model.fixup_units" in params
    assert not [p for p in params if p.startswith("model.ensemble") or p == "updates_per_frame"]
    assert "final/boots_oracle_return" not in metrics and "final/boots_gain" in metrics


def test_mbsac_presets_follow_the_authors():
    recipe = load_recipe("mbsac_boots")
    humanoid = recipe.resolve_config(["env=humanoid"])
    assert humanoid.total_frames == 400_000 and humanoid.sac.alpha_init == 0.05
    assert humanoid.mbsac.policy_updates_per_step == 1 and humanoid.model.fixup_units == 500
    cheetah = recipe.resolve_config(["env=halfcheetah"])
    assert cheetah.mbsac.policy_updates_per_step == 8 and cheetah.model.fixup_blocks == 2
    assert cheetah.sac.fixed_alpha and cheetah.sac.alpha_init == 0.2
    with pytest.raises(ValueError, match="policy_updates_per_step"):
        recipe.resolve_config(["mbsac.policy_updates_per_step=0"])
