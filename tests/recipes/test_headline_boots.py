"""recipes/headline_boots.sh: a data file per bundle that exists, read from its committed copy."""

from __future__ import annotations

import json
import sys

import pytest

from tests.conftest import load_recipe


@pytest.mark.slow
def test_headline_boots_script_writes_one_data_file_per_bundle(tmp_path):
    """``recipes/headline_boots.sh`` on a smoke Humanoid MBSAC run named like the headline's: its
    bundles copied to the agents folder, a data file for each bundle that exists (100, 200),
    every row naming its bundle, none for one not written yet (300)."""
    import os
    import subprocess
    from pathlib import Path

    repo = Path(__file__).resolve().parents[2]
    run = tmp_path / "mbsac_humanoid_s0"
    recipe = load_recipe("mbsac_boots")
    recipe.main(
        recipe.resolve_config(
            [
                "env=humanoid",
                "preset=smoke",
                f"run_dir={run}",
                "eval.boots=false",
                "bundle_every=100",
            ]
        )
    )
    results = tmp_path / "results"
    results.mkdir()
    env = {
        **os.environ, "OUT": str(tmp_path), "SEEDS": "0", "FRAMES": "100 200 300",
        "PYTHON": sys.executable, "RESULTS": str(results), "EPISODES": "2", "MAX_STEPS": "10",
        "AGENTS": str(tmp_path / "agents"),
    }  # fmt: skip
    done = subprocess.run(
        ["bash", "recipes/headline_boots.sh"], cwd=repo, env=env, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "no bundle humanoid-mbsac-s0-300 yet" in done.stdout
    files = sorted(p.name for p in results.iterdir())
    assert files == ["humanoid_mbsac_boots_100.json", "humanoid_mbsac_boots_200.json"]
    assert sorted(p.name for p in (tmp_path / "agents").iterdir()) == [
        "humanoid-mbsac-s0-100",
        "humanoid-mbsac-s0-200",
    ]
    rows = json.loads((results / files[1]).read_text())["rows"]
    assert {(r["variant"], r["k"], r["frames"]) for r in rows} == {
        ("policy", 0, 200),
        ("model", 4, 200),
    }
    assert all(len(r["episodes"]) == 2 for r in rows)
    # the data file is published portable: a bundle outside the repository as RUNS/<name>
    assert {r["agent"] for r in rows} == {"RUNS/humanoid-mbsac-s0-200"}


@pytest.mark.slow
def test_headline_boots_script_evaluates_sac_runs_at_the_horizons_asked(tmp_path):
    """``ALGO=sac``: a SAC run named like ``ALGO=sac headline_humanoid.sh`` names it gives
    ``humanoid_sac_boots_<steps>.json``, with a row per horizon of ``HORIZONS``; an unknown
    ALGO is refused in one line before anything runs."""
    import os
    import subprocess
    from pathlib import Path

    repo = Path(__file__).resolve().parents[2]
    recipe = load_recipe("sac_boots")
    recipe.main(recipe.resolve_config([
        "env=humanoid", "preset=smoke", f"run_dir={tmp_path / 'sac_humanoid_s0'}",
        "eval.boots=false", "bundle_every=100",
    ]))  # fmt: skip
    results = tmp_path / "results"
    env = {
        **os.environ, "OUT": str(tmp_path), "SEEDS": "0", "FRAMES": "100", "ALGO": "sac",
        "PYTHON": sys.executable, "RESULTS": str(results), "EPISODES": "2", "MAX_STEPS": "10",
        "AGENTS": str(tmp_path / "agents"), "HORIZONS": "1 4",
    }  # fmt: skip
    script = ["bash", "recipes/headline_boots.sh"]
    done = subprocess.run(script, cwd=repo, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    rows = json.loads((results / "humanoid_sac_boots_100.json").read_text())["rows"]
    assert {(r["variant"], r["k"]) for r in rows} == {("policy", 0), ("model", 1), ("model", 4)}
    assert {r["identity"] for r in rows} == {"Humanoid-sac_boots-seed0"}
    bad = subprocess.run(script, cwd=repo, env={**env, "ALGO": "mbpo"}, capture_output=True,
                         text=True)  # fmt: skip
    assert bad.returncode == 2 and bad.stderr.strip() == "ALGO must be mbsac or sac, got 'mbpo'"


def test_the_training_script_refuses_an_env_without_a_preset_before_anything_runs(tmp_path):
    """``ENV_NAME`` picks the env preset the runs train with (``ant``: Ant's runs, named
    ``mbsac_ant_s<seed>``); one without a preset for the algorithm is refused in one line."""
    import os
    import subprocess
    from pathlib import Path

    repo = Path(__file__).resolve().parents[2]
    out = tmp_path / "out"
    env = {**os.environ, "OUT": str(out), "ENV_NAME": "hopper", "PYTHON": sys.executable}
    done = subprocess.run(
        ["bash", "recipes/headline_humanoid.sh"], cwd=repo, env=env, capture_output=True,
        text=True,
    )  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.strip() == (
        "ENV_NAME=hopper: no recipes/configs/mbsac_boots/env/hopper.yaml"
    )
    assert not out.exists()  # nothing started
