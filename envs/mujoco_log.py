"""MuJoCo's warnings and its log file, out of the user's way.

MuJoCo prints every warning as ``WARNING: ...`` and appends it to ``MUJOCO_LOG.TXT`` in the
current folder. :func:`quiet_mujoco` (run when :mod:`boots_trl.envs.mujoco_envs` is imported)
drops exactly one warning, :data:`DROPPED_WARNING`, which gymnasium's v5 XML files trigger
on every load (twice per training run) and no user can act on; every other warning is
printed as MuJoCo prints it and written to the log file, whose folder
:func:`set_mujoco_log_dir` picks (a run's own directory; by default
``<tempdir>/boots_trl``), never the current folder.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import mujoco

# gymnasium 1.x's HalfCheetah / Ant / Humanoid XML set <compiler settotalmass=...>, which
# MuJoCo >= 3.3 reports as deprecated each time the model is compiled
DROPPED_WARNING = "compiler attribute 'settotalmass' is deprecated"
LOG_FILE = "MUJOCO_LOG.TXT"
DEFAULT_LOG_DIR = Path(tempfile.gettempdir()) / "boots_trl"
_log_path = DEFAULT_LOG_DIR / LOG_FILE


def mujoco_log_path() -> Path:
    """Where MuJoCo's log file is written now."""
    return _log_path


def set_mujoco_log_dir(folder: str | Path) -> Path:
    """Write MuJoCo's ``MUJOCO_LOG.TXT`` in ``folder`` (created on the first warning);
    returns the file's path."""
    global _log_path
    _log_path = Path(folder) / LOG_FILE
    config = mujoco.MjLogConfig.get()
    config.logfile = str(_log_path)  # what MuJoCo writes itself (errors), as the warnings
    config.set()
    return _log_path


def on_mujoco_warning(message: str) -> None:
    """MuJoCo's warning handler: :data:`DROPPED_WARNING` dropped, any other printed on stderr
    and appended to the log file, as MuJoCo does (``WARNING <time>: <message>``)."""
    if message.startswith(DROPPED_WARNING):
        return
    print(f"WARNING: {message}", file=sys.stderr, flush=True)
    try:
        _log_path.parent.mkdir(parents=True, exist_ok=True)
        with _log_path.open("a") as log:
            log.write(f"WARNING {time.ctime()}: {message}\n\n")
    except OSError:  # the warning is on the console; a log we cannot write is not an error
        pass


def quiet_mujoco() -> None:
    """Install :func:`on_mujoco_warning` and point MuJoCo's log at :func:`mujoco_log_path`."""
    set_mujoco_log_dir(_log_path.parent)
    mujoco.set_mju_user_warning(on_mujoco_warning)
