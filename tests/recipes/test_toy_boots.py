"""Smoke test of recipes/toy_boots.py on the tiny budget, in-process (`fig:random-MDP`)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from tests.conftest import load_recipe
from tests.events import _hparams, _scalars, _shown_first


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
    _check_tensorboard(tmp_path / "tb" / "tb", written)


def _columns(log_dir) -> list[str]:
    """The hparam names a TensorBoard run's experiment summary lists (the HPARAMS columns)."""
    from tensorboard.plugins.hparams import plugin_data_pb2

    events = EventAccumulator(str(log_dir))
    events.Reload()
    content = events.PluginTagToContent("hparams")["_hparams_/experiment"]
    experiment = plugin_data_pb2.HParamsPluginData.FromString(content).experiment
    return sorted(info.name for info in experiment.hparam_infos)


def _check_tensorboard(root, written: dict) -> None:
    """One run per method and seed with plain tags, its settings as hparams and final/* equal
    to the seed's value in the table; the config, table and figure in ``summary``."""
    runs = {
        "dqn16": (
            {"train/return", "loss/qvalue", "eval/normalized_return"},
            {"method": "DQN", "width": 16},
        ),
        **{
            f"boots_dqn16_k{k}": (
                {"eval/normalized_return", "loss/model"},
                {"method": "BOOTS-DQN", "width": 16, "k": k, "model_data": "all"},
            )
            for k in (1, 2)
        },
        "planning": (
            {"eval/normalized_return", "loss/model"},
            {"method": "model-based planning", "k": 10},
        ),
        "mbpo": (
            {
                "train/return",
                "eval/normalized_return",
                "loss/model",
                "loss/qvalue",
                "loss/actor",
                "loss/alpha",
            },
            {"method": "MBPO", "trajectories": 32},
        ),
        "slbo": (
            {
                "train/return",
                "eval/normalized_return",
                "loss/model",
                "loss/objective",
                "loss/critic",
                "loss/entropy",
            },
            {"method": "SLBO", "trajectories": 32, "virtual_episodes": 32},
        ),
    }
    found = sorted(str(p.parent.relative_to(root)) for p in root.rglob("events.out.tfevents.*"))
    assert found == sorted([*(f"{name}__s0" for name in runs), "summary"])
    final = {(r["method"], r["setting"]): r["values"][0] for r in written["table"]}
    expected_final = {
        "dqn16": {"final/normalized_return": final["DQN", "width 16"]},
        "planning": {
            "final/normalized_return": final[
                "model-based planning", "k = remaining horizon (32 traj.)"
            ]
        },
        "mbpo": {
            "final/normalized_return": final["MBPO", "SAC, policy/Q 512, M = k = G = 5 (32 traj.)"]
        },
        "slbo": {
            "final/normalized_return": final[
                "SLBO", "PPO, policy/V 512, 5 PPO iterations (32 traj.)"
            ]
        },
    }
    for k in (1, 2):
        setting = f"width 16, k = {k}"
        expected_final[f"boots_dqn16_k{k}"] = {
            "final/normalized_return": final["BOOTS-DQN", setting],
            "final/normalized_return_true_model": final[
                "BOOTS-DQN, true model (diagnosis)", setting
            ],
            "final/normalized_return_optimal_q": final[
                "BOOTS, learned model + exact Q* (diagnosis)", setting
            ],
        }
    metrics_declared = [
        "final/normalized_return",
        "final/normalized_return_optimal_q",
        "final/normalized_return_true_model",
    ]
    columns = None
    for name, (tags, settings) in runs.items():
        log_dir = root / f"{name}__s0"
        scalars = _scalars(log_dir)
        assert set(scalars) == tags | set(expected_final[name]), name
        events = EventAccumulator(str(log_dir))
        events.Reload()
        for tag, value in expected_final[name].items():
            (event,) = events.Scalars(tag)  # once, at the last evaluation's step
            assert event.value == pytest.approx(value, rel=1e-6) and event.step > 0, (name, tag)
        params, metrics = _hparams(log_dir)
        assert params["recipe"] == "toy_boots" and params["seed"] == 0, name
        assert params["budget"] == "tiny" and params.items() >= settings.items(), (name, params)
        assert sorted(metrics) == metrics_declared, name
        assert _shown_first(log_dir) == ["budget", "k", "method", "seed", "width"], name
        # every run lists every method's hparams, so the dashboard's columns are complete
        columns = columns or _columns(log_dir)
        assert _columns(log_dir) == columns and set(params) <= set(columns), name
    assert {"width", "k", "virtual_episodes", "seed", "method"} <= set(columns)
    events = EventAccumulator(str(root / "summary"))
    events.Reload()
    assert "figures/random_mdp" in events.Tags()["images"]
    assert not events.Tags()["scalars"]
    texts = {tag for tag, _ in events.PluginTagToContent("text").items()}
    assert {"config/text_summary", "table/text_summary"} <= texts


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
