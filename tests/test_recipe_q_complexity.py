"""Smoke test of recipes/q_complexity.py on a tiny budget, in-process."""

from __future__ import annotations

import json

import pytest
from conftest import load_recipe
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator


def test_q_complexity_recipe_writes_figures_json_and_tensorboard(tmp_path):
    recipe = load_recipe("q_complexity")
    cfg = recipe.apply_overrides(
        recipe.QComplexityConfig(),
        [
            "num_mdps=12",
            "workers=2",
            f"output_dir={tmp_path / 'out'}",
            f"log_dir={tmp_path / 'tb'}",
        ],
    )
    summary = recipe.main(cfg)
    out = tmp_path / "out"
    assert (out / "policy_pieces_histogram.png").stat().st_size > 5_000
    assert (out / "truly_random_examples.png").stat().st_size > 5_000
    written = json.loads((out / "summary.json").read_text())
    assert written["semi_rand"]["above_threshold"]["threshold"] == 1000
    assert 0.0 <= written["rand"]["above_threshold"]["fraction"] <= 1.0
    listed = written["listed_mdp"]["as_printed"]
    assert listed["policy_pieces"] > 100 and listed["q_pieces_total"] > listed["policy_pieces"]
    per_mdp = json.loads((out / "per_mdp.json").read_text())
    assert [row["seed"] for row in per_mdp["rand"]] == list(range(12))
    assert summary["listed_mdp"] == written["listed_mdp"]
    events = EventAccumulator(str(next((tmp_path / "tb").rglob("events.out.tfevents.*")).parent))
    events.Reload()
    scalars = set(events.Tags()["scalars"])
    assert {
        "rand/fraction_above_100",
        "semi_rand/fraction_above_1000",
        "listed/as_printed/policy_pieces",
    } <= scalars
    assert "figures/histogram" in events.Tags()["images"]


def test_q_complexity_rejects_unknown_keys():
    recipe = load_recipe("q_complexity")
    with pytest.raises(KeyError, match="valid keys here"):
        recipe.apply_overrides(recipe.QComplexityConfig(), ["num_mpds=3"])
