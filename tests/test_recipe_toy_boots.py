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
    for method in ("mbpo", "slbo"):
        run = summary["runs"][method][0]
        assert run["finite_losses"] and run["policy_pieces"] >= 1
        assert [row["trajectories"] for row in run["history"]] == [16, 32]
    assert len(summary["runs"]["mbpo"][0]["q_pieces"]) == 2
    table = (out / "table.md").read_text()
    assert "| BOOTS-DQN | width 16, k = 2 |" in table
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
    off = recipe.resolve_config(["budget=tiny", "baselines="])
    assert off.baselines == ()
    paper = recipe.resolve_config(["budget=paper", "seeds=0"])
    assert paper.num_trajectories == 1_000_000 and paper.widths[-1] == 2**14
    assert paper.seeds == (0,)
