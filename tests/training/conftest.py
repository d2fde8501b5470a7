"""Fixtures shared by the training tests."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.training.helpers import _train


@pytest.fixture(scope="package")  # one run for every module here
def finished_run(tmp_path_factory) -> Path:
    """A finished 200-step smoke run (checkpoints at 100 and 200), copied by each test."""
    run_dir = tmp_path_factory.mktemp("base") / "run"
    cwd = os.getcwd()
    os.chdir(run_dir.parent)
    try:
        _train(run_dir)
    finally:
        os.chdir(cwd)
    return run_dir
