"""Every Python block of the README and the guides runs as printed, as TorchRL runs its
tutorials: the blocks of one file in order, in one namespace, from the repository's root."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# the guides whose blocks are whole programs, each file's blocks in order in one namespace
GUIDES = ["README.md", "docs/usage.md", "docs/mujoco.md", "docs/planner.md"]
BLOCK = re.compile(r"```python\n(.*?)```", re.S)


@pytest.mark.parametrize("guide", GUIDES)
def test_the_python_blocks_of_a_guide_run_as_printed(guide, monkeypatch):
    blocks = BLOCK.findall((ROOT / guide).read_text())
    assert blocks, f"{guide} has no python block"
    monkeypatch.chdir(ROOT)
    namespace: dict = {"__name__": f"docs_{Path(guide).stem}"}
    for number, block in enumerate(blocks):
        code = compile(block, f"{guide} block {number}", "exec")
        exec(code, namespace)  # noqa: S102 (our own docs)
    assert os.getcwd() == str(ROOT)
