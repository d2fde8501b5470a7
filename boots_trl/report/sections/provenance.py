"""Every data file with the command, commit, machine, date and wall time behind it."""

from __future__ import annotations

from boots_trl.provenance import shown_command
from boots_trl.report.data import commands_of


def provenance_of(data: dict) -> dict:
    """A data file's provenance (a frontier's: its last agent's)."""
    p = data.get("provenance", {})
    if not p and data.get("agents"):
        p = data["agents"][-1].get("provenance", {})
    return p


def row(name: str, data: dict) -> dict:
    """One file's row: commands (a merge's: its sources'), commits, machine, date, wall time
    (a merge's: the sum over its sources, although they may have run side by side)."""
    p = provenance_of(data)
    commit = (p.get("commit") or "")[:12] or f"{p.get('committed_in', '?')} (added in)"
    wall = p.get("wall_seconds")
    command = shown_command(p.get("command", "?"))
    sources = p.get("sources", [])
    if sources:
        command = "`; `".join(c for s in sources for c in commands_of(s))
        commit = ", ".join(sorted({str(s.get("commit", "?"))[:12] for s in sources}))
        walls = [s.get("wall_seconds") for s in sources]
        wall = sum(walls) if all(isinstance(w, (int, float)) for w in walls) else wall
    return {"name": name, "command": command, "commit": commit,
            "machine": p.get("machine", "?"), "date": p.get("date", "?"),
            "wall": wall if isinstance(wall, (int, float)) else None}  # fmt: skip


def context(results: dict[str, dict], where: dict) -> dict:
    """A row per data file, by name."""
    return {"files": [row(n, d) for n, d in results.items()]}
