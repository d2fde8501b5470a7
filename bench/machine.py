"""One line describing the machine a benchmark ran on (printed by every bench script)."""

from __future__ import annotations

import os
import platform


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


def run_in_temp_dir(main) -> None:
    """Run ``main()`` in a temporary working directory (MuJoCo writes MUJOCO_LOG.TXT there)."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        os.chdir(tmp)
        main()
