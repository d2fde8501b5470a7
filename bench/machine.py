"""One line describing the machine a benchmark ran on (printed by every bench script)."""

from __future__ import annotations

import os

from boots_trl.provenance import describe_machine

__all__ = ["describe_machine", "run_in_temp_dir"]


def run_in_temp_dir(main) -> None:
    """Run ``main()`` in a temporary working directory (MuJoCo writes MUJOCO_LOG.TXT there)."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        os.chdir(tmp)
        main()
