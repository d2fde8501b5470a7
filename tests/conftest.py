"""Shared test helpers: load a recipe script as a module, run tests away from the repo root."""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import pytest
import torch

from boots_trl.config import import_script

RECIPES = Path(__file__).resolve().parents[1] / "recipes"


def load_recipe(name: str) -> ModuleType:
    """Import ``recipes/<name>.py`` (recipes are scripts, not an installed package)."""
    return import_script(RECIPES / f"{name}.py")


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """Tests run small batches: one torch thread avoids contention on the 2-core CI machine."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(autouse=True)
def _run_in_tmp_dir(tmp_path, monkeypatch):
    """MuJoCo and loggers write files into the working directory: keep them out of the repo."""
    monkeypatch.chdir(tmp_path)
