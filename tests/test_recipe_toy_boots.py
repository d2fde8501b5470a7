"""Smoke test of recipes/toy_boots.py on the tiny budget, in-process (`fig:random-MDP`)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import load_recipe
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator


def test_toy_boots_recipe_tiny_budget(tmp_path):
    recipe = load_recipe("toy_boots")
    cfg = recipe.resolve_config(
        ["budget=tiny", f"output_dir={tmp_path / 'out'}", f"log_dir={tmp_path / 'tb'}"]
    )
    assert cfg.num_trajectories == 64 and cfg.boots_k == (1, 2)
    summary = recipe.main(cfg)
    out = tmp_path / "out"
    assert (out / "random_mdp.png").stat().st_size > 5_000
    written = json.loads((out / "summary.json").read_text())
    methods = [(r["method"], r["setting"]) for r in written["table"]]
    assert methods == [
        ("optimal (exact solve)", "-"),
        ("DQN", "width 16"),
        ("BOOTS-DQN", "width 16, k = 1"),
        ("BOOTS-DQN", "width 16, k = 2"),
        ("BOOTS-DQN, true model (diagnosis)", "width 16, k = 1"),
        ("BOOTS-DQN, true model (diagnosis)", "width 16, k = 2"),
        ("BOOTS, learned model + exact Q* (diagnosis)", "width 16, k = 1"),
        ("BOOTS, learned model + exact Q* (diagnosis)", "width 16, k = 2"),
        ("MBPO", "SAC, policy/Q 512, M = k = G = 5 (32 traj.)"),
        ("SLBO", "PPO, policy/V 512, 5 PPO iterations (32 traj.)"),
        ("model-based planning", "k = remaining horizon (32 traj.)"),
    ]
    for row in written["table"]:
        assert 0.0 < row["final_normalized_return"] <= 1.05
    assert written["exact_pieces"] == {"q_pieces": [16137, 15391], "policy_pieces": 1226}
    dqn_run = summary["runs"]["dqn"]["16"][0]
    assert dqn_run["finite_losses"]
    assert all(np.isfinite(row["loss"]) for row in dqn_run["history"])
    assert len(dqn_run["q_pieces"]) == 2 and dqn_run["policy_pieces"] >= 1
    final = dqn_run["history"][-1]  # the diagnosis: only at the last evaluation
    assert set(final["boots_true_model"]) == set(final["boots_optimal_q"]) == {1, 2}
    assert len(final["model_error"]) == 2 and all(e >= 0 for e in final["model_error"])
    assert "boots_true_model" not in dqn_run["history"][0]
    assert final["model_samples"] == 64 * 10  # every sample of the run (alg:boots)
    for method in ("mbpo", "slbo"):
        run = summary["runs"][method][0]
        assert run["finite_losses"] and run["policy_pieces"] >= 1
        assert [row["trajectories"] for row in run["history"]] == [16, 32]
    assert len(summary["runs"]["mbpo"][0]["q_pieces"]) == 2
    table = (out / "table.md").read_text()
    assert table.startswith("budget=tiny: 64 trajectories per DQN, 4 updates per 16 episodes")
    assert "| BOOTS-DQN | width 16, k = 2 |" in table
    from boots_trl.experiments.toy import replot

    redrawn = replot(out / "summary.json", tmp_path / "redrawn.png")
    assert redrawn.stat().st_size > 5_000
    assert "| MBPO |" in table and "| SLBO |" in table
    events = EventAccumulator(str(next((tmp_path / "tb").rglob("events.out.tfevents.*")).parent))
    events.Reload()
    scalars = set(events.Tags()["scalars"])
    assert {
        "loss/qvalue/dqn16/seed0",
        "train/return/dqn16/seed0",
        "eval/policy_return/dqn16/seed0",
        "eval/boots_return/k1/seed0",
        "eval/boots_return/k2/seed0",
        "eval/planning_return/seed0",
        "loss/model/dqn16/seed0",
        "loss/model/planning/seed0",
        "eval/policy_return/mbpo/seed0",
        "eval/policy_return/slbo/seed0",
        "loss/qvalue/mbpo/seed0",
        "loss/actor/mbpo/seed0",
        "loss/objective/slbo/seed0",
        "loss/critic/slbo/seed0",
        "loss/model/mbpo/seed0",
        "loss/model/slbo/seed0",
        "train/return/slbo/seed0",
    } <= scalars
    assert "figures/random_mdp" in events.Tags()["images"]


def test_toy_boots_config_errors():
    recipe = load_recipe("toy_boots")
    with pytest.raises(ValueError, match="budget must be one of"):
        recipe.resolve_config(["budget=huge"])
    with pytest.raises(ValueError, match="valid keys in the top level"):
        recipe.resolve_config(["widht=3"])
    with pytest.raises(ValueError, match="baselines must be distinct names from"):
        recipe.resolve_config(["budget=tiny", "baselines=mbpo,trpo"])
    with pytest.raises(ValueError, match="boots_model_data must be one of"):
        recipe.resolve_config(["budget=tiny", "boots_model_data=last"])
    long = recipe.resolve_config(["budget=long"])
    assert long.updates_per_batch == 320 and long.seeds == (0, 1, 2, 3, 4)
    off = recipe.resolve_config(["budget=tiny", "baselines="])
    assert off.baselines == ()
    paper = recipe.resolve_config(["budget=paper", "seeds=0"])
    assert paper.num_trajectories == 1_000_000 and paper.widths[-1] == 2**14
    assert paper.seeds == (0,)


def test_toy_boots_time_feature_and_replay_model_data(tmp_path):
    """``time_feature=true`` plans through a model that advances t / H (was a shape error);
    ``boots_model_data=replay`` fits the model on the DQN's 1e4 replay only."""
    recipe = load_recipe("toy_boots")
    cfg = recipe.resolve_config(
        [
            "budget=tiny",
            "time_feature=true",
            "boots_model_data=replay",
            "num_trajectories=1088",
            "num_envs=64",
            "baselines=[]",
            "mb_trajectories=64",
            f"output_dir={tmp_path}",
        ]
    )
    summary = recipe.main(cfg)
    final = summary["runs"]["dqn"]["16"][0]["history"][-1]
    assert final["model_samples"] == 10_000  # the replay's capacity, not the 10880 collected
    assert all(0.0 < final["boots"][k] <= 1.05 for k in (1, 2))
    assert all(0.0 < final["boots_true_model"][k] <= 1.05 for k in (1, 2))


def test_boots_evaluation_does_not_change_the_dqn(tmp_path):
    """BOOTS is test-time only: the DQN trains the same whether or not BOOTS runs on it."""
    recipe = load_recipe("toy_boots")
    common = ["budget=tiny", "widths=[16,8]", "baselines=[]", "mb_trajectories=16"]
    histories = {}
    for boots_width in (16, 8):
        cfg = recipe.resolve_config(
            [*common, f"boots_width={boots_width}", f"output_dir={tmp_path / str(boots_width)}"]
        )
        histories[boots_width] = recipe.main(cfg)["runs"]["dqn"]["16"][0]["history"]
    with_boots, without = histories[16], histories[8]
    assert "boots" in with_boots[-1] and "boots" not in without[-1]
    assert [(r["loss"], r["dqn"]) for r in with_boots] == [(r["loss"], r["dqn"]) for r in without]
