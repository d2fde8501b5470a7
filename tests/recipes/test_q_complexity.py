"""Smoke test of recipes/q_complexity.py on a tiny budget, in-process."""

from __future__ import annotations

import json

import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from tests.conftest import load_recipe
from tests.events import _hparams


def test_q_complexity_recipe_writes_figures_json_and_tensorboard(tmp_path):
    recipe = load_recipe("q_complexity")
    cfg = recipe.resolve_config(
        [
            "num_mdps=12",
            "workers=2",
            "horizons=6,10",
            f"output_dir={tmp_path / 'out'}",
        ],
    )
    assert cfg.horizons == (6, 10)  # the pre-Hydra spelling horizons=6,10 still works
    summary = recipe.main(cfg)
    out = tmp_path / "out"
    assert (out / "policy_pieces_histogram.png").stat().st_size > 5_000
    assert (out / "truly_random_examples.png").stat().st_size > 5_000
    written = json.loads((out / "summary.json").read_text())
    assert set(written["horizons"]) == {"6", "10"}
    at_10 = written["horizons"]["10"]
    assert at_10["semi_rand"]["above_threshold"]["threshold"] == 1000
    assert 0.0 <= at_10["rand"]["above_threshold"]["fraction"] <= 1.0
    listed = at_10["listed_mdp"]["as_printed"]
    # the exact counts of the listed MDP at T = 10 (checked against brute force in results.md)
    assert listed["policy_pieces"] == 1226 and listed["q_pieces_per_action"] == [16137, 15391]
    # a longer horizon can only refine the piece structure of these MDPs
    shorter = written["horizons"]["6"]["listed_mdp"]["as_printed"]
    assert shorter["policy_pieces"] < listed["policy_pieces"]
    per_mdp = json.loads((out / "per_mdp.json").read_text())
    assert [row["seed"] for row in per_mdp["10"]["rand"]] == list(range(12))
    assert summary["horizons"]["10"]["listed_mdp"] == at_10["listed_mdp"]
    events = EventAccumulator(
        str(next((tmp_path / "out" / "tb").rglob("events.out.tfevents.*")).parent)
    )
    events.Reload()
    # results as one markdown table and the figures as images, not one-point scalar charts
    assert not events.Tags()["scalars"]
    assert {"figures/histogram", "figures/truly_random"} <= set(events.Tags()["images"])
    (text,) = events.Tensors("q_complexity/table/text_summary")
    table = text.tensor_proto.string_val[0].decode()
    fraction = at_10["rand"]["above_threshold"]
    assert f"| 10 | RAND | 12 | > 100: {fraction['fraction']:.3f} +- " in table
    assert "| 10 | as printed | 1226 | 16137/15391 | 31528 |" in table
    assert "| 6 | SEMI-RAND | 12 | > 1000: " in table
    params, metrics = _hparams(events.path)
    assert params["recipe"] == "q_complexity" and params["num_mdps"] == 12 and metrics == []


def test_q_complexity_rejects_unknown_keys():
    recipe = load_recipe("q_complexity")
    with pytest.raises(ValueError, match="valid keys in the top level"):
        recipe.resolve_config(["num_mpds=3"])
    with pytest.raises(ValueError, match="num_mdps must be >= 1, got -3"):
        recipe.resolve_config(["num_mdps=-3"])
