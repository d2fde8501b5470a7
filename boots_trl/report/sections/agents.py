"""The evaluation bundles shipped with the results: name, env steps, size, and the total."""

from __future__ import annotations

import json
from pathlib import Path


def context(results: dict[str, dict], where: dict) -> dict | None:
    """Every bundle under ``<results_dir>/agents`` with its env steps and size."""
    from boots_trl.training.bundle import is_bundle

    folder = Path(where["results_dir"]) / "agents"
    bundles = sorted(p for p in folder.iterdir() if is_bundle(p)) if folder.is_dir() else []
    if not bundles:
        return None
    rows = [
        {"name": b.name, "size": sum(f.stat().st_size for f in b.iterdir()),
         "frames": json.loads((b / "config.json").read_text())["bundle"]["frames"]}
        for b in bundles
    ]  # fmt: skip
    return {"bundles": rows, "total": sum(r["size"] for r in rows)}
