"""`boots_trl/provenance.py`: a data file names this checkout's commit and the command."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_provenance_names_this_checkouts_commit_and_the_command():
    import subprocess
    import sys

    from boots_trl.provenance import provenance

    head = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    record = provenance(12.34, command=None)
    assert record["commit"].split("+")[0] == head and record["wall_seconds"] == 12.3
    assert "cores=" in record["machine"] and record["command"].startswith("python")
    argv = sys.argv
    try:
        sys.argv = ["recipes/x.py", "a=1", "hydra.searchpath=[file:///x]"]
        assert provenance(0.0)["command"] == "python recipes/x.py a=1"
    finally:
        sys.argv = argv
