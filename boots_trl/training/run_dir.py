"""What a run directory holds besides checkpoints: the resolved config, and loading a run back.

``<run_dir>/config.json`` = ``{"recipe": name, "config": resolved config}``, written
atomically (temp file + rename) by every run; :func:`load_run` rebuilds any run from it and
its newest checkpoint.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

from boots_trl.config import config_from_dict, config_to_dict

CONFIG_FILE = "config.json"
# keys older runs stored that the config no longer has (dropped on load, nothing else changes)
RETIRED_KEYS = ("exp_name",)


def write_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temp file and a rename (never half a file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    temp.write_text(text)
    os.replace(temp, path)


def save_config(cfg: object, recipe: str) -> None:
    """Write ``run_dir/config.json`` (read back by :func:`load_run`)."""
    payload = {"recipe": recipe, "config": config_to_dict(cfg)}
    write_atomic(Path(cfg.run_dir) / CONFIG_FILE, json.dumps(payload, indent=1))


def read_config(run_dir: str | Path) -> tuple[str, object]:
    """``(recipe, config)`` stored in ``run_dir``."""
    from boots_trl.training.algorithms import algorithm

    path = Path(run_dir) / CONFIG_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: is {run_dir} a sac_boots / mbsac_boots run?")
    payload = json.loads(path.read_text())
    recipe = payload.get("recipe")
    config_class = algorithm(recipe).config_class
    data = {k: v for k, v in payload["config"].items() if k not in RETIRED_KEYS}
    return recipe, config_from_dict(config_class, data)


def load_run(run_dir: str | Path, device: str | None = None):
    """Rebuild a finished or interrupted run from ``run_dir`` (config.json + newest checkpoint).

    ``device`` (optional) loads it onto another device than it was trained on. Returns the
    :class:`~boots_trl.training.online.OnlineRun` with ``run.recipe`` set.
    """
    from boots_trl.training.algorithms import algorithm
    from boots_trl.training.online import build_run

    recipe, cfg = read_config(run_dir)
    cfg = dataclasses.replace(cfg, run_dir=str(run_dir), resume=True)
    if device is not None:
        cfg = dataclasses.replace(cfg, device=device)
    run = build_run(algorithm(recipe).validate(cfg))
    if not run.resumed:
        raise FileNotFoundError(f"no checkpoint under {Path(run_dir) / 'checkpoints'}")
    run.recipe = recipe
    return run
