"""`boots_trl/training/algorithms.py`: a trained run loads back from its directory
(`load_run`)."""

from __future__ import annotations

import dataclasses

import pytest


def test_sac_run_loads_back_from_its_directory(tmp_path):
    from boots_trl.training import load_run
    from tests.conftest import load_recipe

    recipe = load_recipe("sac_boots")
    run_dir = tmp_path / "run"
    cfg = recipe.resolve_config(["preset=smoke", f"run_dir={run_dir}", "eval.boots=false"])
    recipe.main(cfg)
    run = load_run(run_dir)
    assert run.resumed and run.state.frames == 200 and len(run.buffer) == 200
    assert run.cfg == dataclasses.replace(cfg, resume=True) and run.recipe == "sac_boots"
    with pytest.raises(FileNotFoundError, match="config.json"):
        load_run(tmp_path)
