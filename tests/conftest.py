"""Shared test helpers: load a recipe script as a module, run tests away from the repo root."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType

import pytest
import torch
from hypothesis import settings

RECIPES = Path(__file__).resolve().parents[1] / "recipes"

# Property tests draw the same examples on every run (CI gives the same verdict for the same
# commit); HYPOTHESIS_PROFILE=explore draws new ones, to look for counterexamples.
settings.register_profile("repeatable", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))


def load_recipe(name: str) -> ModuleType:
    """Import ``recipes/<name>.py`` for a test (recipes are entry points, not a package; they
    import nothing from each other, only ``boots_trl``)."""
    module_name = f"recipe_{name}"
    if module_name not in sys.modules:
        spec = importlib.util.spec_from_file_location(module_name, RECIPES / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        sys.modules[module_name] = module
    return sys.modules[module_name]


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


def transition_buffer(
    observations: torch.Tensor, action_dim: int, next_observations: torch.Tensor | None = None
):
    """A replay buffer of one zero-action, zero-reward, not-done transition per row of
    ``observations`` (``next_observations`` defaults to the same states)."""
    from tensordict import TensorDict
    from torchrl.data import LazyTensorStorage, ReplayBuffer

    n = observations.shape[0]
    buffer = ReplayBuffer(storage=LazyTensorStorage(n))
    nxt = observations if next_observations is None else next_observations
    buffer.extend(
        TensorDict(
            {
                "observation": observations,
                "action": torch.zeros(n, action_dim),
                "next": {
                    "observation": nxt,
                    "reward": torch.zeros(n, 1),
                    "done": torch.zeros(n, 1, dtype=torch.bool),
                    "terminated": torch.zeros(n, 1, dtype=torch.bool),
                },
            },
            [n],
        )
    )
    return buffer
