"""Where a result came from: the machine, the commit, the command and its wall time.

Every data file under ``docs/results/`` carries this record (``"provenance"``), so a number on
the results page can be traced to the code and the machine that produced it.
"""

from __future__ import annotations

import datetime
import os
import platform
import re
import subprocess
import sys
from pathlib import Path


def describe_machine() -> str:
    """CPU model, logical cores, Python, numpy and torch versions, torch threads."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as handle:
            for line in handle:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    parts = [f"cpu={cpu}", f"cores={os.cpu_count()}", f"python={platform.python_version()}"]
    try:
        import numpy

        parts.append(f"numpy={numpy.__version__}")
    except ImportError:
        pass
    try:
        import torch

        parts.append(f"torch={torch.__version__} threads={torch.get_num_threads()}")
        if torch.cuda.is_available():
            parts.append(f"gpu={torch.cuda.get_device_name(0)}")
    except ImportError:
        pass
    return "machine: " + ", ".join(parts)


def git_commit(path: str | Path | None = None) -> str:
    """The commit of the checkout that ran (``+dirty`` with uncommitted changes): the one
    holding ``path``, else the running script's, the package's or the working directory's
    (an installed, non-editable package is no checkout); ``"unknown"`` outside any."""
    if path is not None:
        return _commit_at(Path(path))
    script = Path(sys.argv[0]).resolve().parent if sys.argv and sys.argv[0] else Path.cwd()
    for where in (script, Path(__file__).resolve().parent, Path.cwd()):
        commit = _commit_at(where)
        if commit != "unknown":
            return commit
    return "unknown"


def _commit_at(where: Path) -> str:
    """``git rev-parse HEAD`` (+dirty) at ``where``, or ``"unknown"``."""
    where = str(where)
    try:
        commit = subprocess.run(
            ["git", "-C", where, "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", where, "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return (commit + ("+dirty" if dirty else "")) if commit else "unknown"


def provenance(seconds: float, command: str | None = None) -> dict:
    """The record a data file carries: command, commit, machine, UTC date, wall seconds."""
    return {
        "command": command if command is not None else recipe_command(),
        "commit": git_commit(),
        "machine": describe_machine().removeprefix("machine: "),
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "wall_seconds": round(float(seconds), 1),
    }


def shell_word(arg: str) -> str:
    """``arg`` as a shell reads it back: in double quotes where it holds quotes or spaces (a
    normalised ``planner=['cem.search=fast']``), as it is otherwise; quoted words stay."""
    if arg.startswith('"') or not any(c in arg for c in "'\" \t"):
        return arg
    return '"' + "".join("\\" + c if c in '"$`\\' else c for c in arg) + '"'


def recipe_command() -> str:
    """The command line that is running, without the search path a recipe adds for Hydra, in
    words a shell reads back as they are (:func:`shell_word`)."""
    args = [a for a in sys.argv if not a.startswith("hydra.searchpath=")]
    return " ".join(["python", *map(shell_word, args)])


MACHINE_PATH = re.compile(r"/(?:work|tmp|root|home)/[^\s,\[\]'\"]*")


def portable_command(text: str) -> str:
    """``text`` without this machine's absolute paths: a recipe of any checkout as
    ``recipes/<name>``, a file under a checkout's ``docs/results/`` relative to the repo, any
    other folder as ``RUNS/<its name>``."""

    def relative(match: re.Match) -> str:
        path = match.group()
        for anchor in ("/recipes/", "/docs/results/"):
            if anchor in path:
                return anchor[1:] + path.rsplit(anchor, 1)[1]
        return "RUNS/" + Path(path).name

    return MACHINE_PATH.sub(relative, text)


def shown_command(text: str) -> str:
    """A recorded command as the page shows it: :func:`portable_command`, each word as a shell
    reads it back (:func:`shell_word`; records written before commands were quoted)."""
    return portable_command(" ".join(shell_word(w) for w in text.split(" ")))


def portable_paths(value: object) -> object:
    """A JSON value with :func:`portable_command` applied to every string in it (the form a
    committed data file keeps: paths relative to the repo or to a ``RUNS`` folder)."""
    if isinstance(value, str):
        return portable_command(value)
    if isinstance(value, list):
        return [portable_paths(v) for v in value]
    if isinstance(value, dict):
        return {k: portable_paths(v) for k, v in value.items()}
    return value
