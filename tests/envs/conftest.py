"""Fixtures shared by the env tests."""

from __future__ import annotations

import pytest

from boots_trl.envs import paper_semi_rand_mdp


@pytest.fixture(scope="module")
def mdp():
    return paper_semi_rand_mdp()
