"""Runs for the run-directory tests: a smoke SAC run in a given directory, the digests
of a directory's files, a copy of a run."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

from tests.conftest import load_recipe

SMOKE = ["preset=smoke", "eval.boots=false"]


def _train(run_dir: Path, *overrides: str) -> dict:
    recipe = load_recipe("sac_boots")
    return recipe.main(recipe.resolve_config([*SMOKE, f"run_dir={run_dir}", *overrides]))


def _snapshot(root: Path) -> dict[str, str]:
    """Every file under ``root`` (the lock file aside) with its SHA-256."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.name != ".lock"
    }


def _copy(run: Path, tmp_path: Path) -> Path:
    target = tmp_path / "run"
    shutil.copytree(run, target)
    return target
