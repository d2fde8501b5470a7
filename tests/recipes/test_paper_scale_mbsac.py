"""recipes/paper_scale_mbsac.sh: its commands resolve, and the whole script runs on a
tiny budget on CPU."""

from __future__ import annotations

import json
import sys

from tests.conftest import load_recipe


def test_paper_scale_script_commands_resolve():
    """The GPU script's training commands name real presets and keys (checked by the recipe)."""
    import os
    import subprocess
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "recipes" / "paper_scale_mbsac.sh"
    env = {**os.environ, "DRY_RUN": "1", "DEVICE": "cpu"}
    out = subprocess.run(["bash", str(script)], env=env, capture_output=True, text=True, check=True)
    commands = out.stdout.strip().splitlines()
    assert len(commands) == 10  # 2 envs x 5 seeds
    recipe = load_recipe("mbsac_boots")
    for line in commands:
        argv = line.split()[2:]
        cfg = recipe.resolve_config(argv)
        assert cfg.total_frames == 400_000 and cfg.env in ("Humanoid", "Ant")


def test_paper_scale_script_end_to_end_on_a_tiny_budget(tmp_path):
    """The whole GPU script (train, per-run ablations, merge) with smoke-sized runs on CPU."""
    import os
    import subprocess
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "recipes" / "paper_scale_mbsac.sh"
    env = {
        **os.environ,
        "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
        "DEVICE": "cpu",
        "SEEDS": "0 1",
        "ENVS": "ant",
        "OUT": str(tmp_path),
        "TRAIN_EXTRA": "preset=smoke total_frames=150 eval.boots=false",
        "HORIZONS": "1,2",
        "MODEL_STEPS": "4",
        "ORACLE_STEPS": "3",
    }
    subprocess.run(["bash", str(script)], env=env, check=True, capture_output=True, timeout=600)
    expected = {"model": {"policy", "model"}, "oracle": {"policy", "model", "oracle"}}
    for kind, variants in expected.items():
        merged = json.loads((tmp_path / f"ablation_ant_{kind}" / "results.json").read_text())
        assert {r["run"] for r in merged["rows"]} == {"mbsac_ant_s0", "mbsac_ant_s1"}
        assert {r["variant"] for r in merged["rows"]} == variants
