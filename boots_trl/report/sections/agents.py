"""The evaluation bundles shipped with the results: name, env steps, size, the training run
and the training it took where the bundle records them, the data files that cite it, and the
total; the bundles retired from the working tree for size, with the command restoring each."""

from __future__ import annotations

import json
from pathlib import Path


def context(results: dict[str, dict], where: dict) -> dict | None:
    """Every bundle under ``<results_dir>/agents`` with its env steps, size, training run (when
    it started) and training (wall time, env steps per second, machine; ``None`` for bundles
    written before they recorded it)."""
    from boots_trl.training.bundle import (
        MAX_BUNDLES_BYTES,
        bundle_bytes,
        is_bundle,
        restore_command,
        retired_bundles,
    )

    folder = Path(where["results_dir"]) / "agents"
    bundles = sorted(p for p in folder.iterdir() if is_bundle(p)) if folder.is_dir() else []
    if not bundles:
        return None
    retired = [
        {**entry, "name": name, "cited_by": cited_by(results, name),
         "restore": restore_command(entry.get("path", folder / name), entry)}
        for name, entry in sorted(retired_bundles(folder).items())
    ]  # fmt: skip
    metadata = {b.name: json.loads((b / "config.json").read_text())["bundle"] for b in bundles}
    rows = [
        {"name": b.name, "size": bundle_bytes(b),
         "frames": metadata[b.name]["frames"], "training": metadata[b.name].get("training"),
         "run_started": metadata[b.name].get("run_started"),
         "cited_by": cited_by(results, b.name)}
        for b in bundles
    ]  # fmt: skip
    return {"bundles": rows, "total": sum(r["size"] for r in rows),
            "budget": MAX_BUNDLES_BYTES, "retired": retired}  # fmt: skip


def cited_by(results: dict[str, dict], bundle: str) -> list[str]:
    """The data files with a row that names ``bundle`` as its agent, by name."""
    return sorted(
        name for name, data in results.items()
        if any(Path(str(r.get("agent") or "")).name == bundle for r in data.get("rows", []))
    )  # fmt: skip
