"""`PlannerConfig` and `CEMConfig` (`boots_trl/planners/config.py`): the one home of
every planner setting and its default."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from torchrl.data import Bounded

from boots_trl import planners
from boots_trl.planners import BootsPlanner, CallableTransition, CEMConfig, PlannerConfig
from tests.planners.helpers import LQR


def test_planner_config_is_the_one_home_of_the_settings():
    """``PlannerConfig``: frozen, its ``"auto"`` choices resolved for the action space in
    ``planner.config``, keyword settings override a given config, and bad settings raise
    naming the field (unknown ones listing the valid names)."""
    lqr = LQR()
    spec = Bounded(low=-1.0, high=1.0, shape=(1,), dtype=torch.float64)
    planner = BootsPlanner(
        CallableTransition(lqr.dynamics, lqr.reward), lqr.q, action_spec=spec, horizon=2
    )
    assert planner.config.method == "cem_action" and planner.config.terminal_action == "optimise"
    assert planner.config.cem.keep_elites == CEMConfig().num_elites and planner.config.compile
    with pytest.raises(dataclasses.FrozenInstanceError):
        planner.config.horizon = 3
    given = PlannerConfig(horizon=3, cem=CEMConfig(num_candidates=8, num_elites=4))
    planner = BootsPlanner(
        CallableTransition(lqr.dynamics, lqr.reward),
        lqr.q,
        action_spec=spec,
        config=given,
        horizon=1,
        cem={"num_iterations": 2},
    )
    assert planner.config.horizon == 1 and planner.config.cem.num_iterations == 2
    cem = planner.config.cem
    assert cem.num_candidates == 8 and cem.keep_elites == 4  # min(E, N - 1)
    assert not hasattr(planner, "horizon")  # one home: the settings are read from the config
    assert CEMConfig(num_candidates=4, num_elites=4).kept_elites == 3
    with pytest.raises(ValueError, match="max_episode_steps must be an int >= 1"):
        PlannerConfig(max_episode_steps=0).validate()
    with pytest.raises(ValueError, match="cem.keep_elites must be None or in"):
        PlannerConfig(cem=CEMConfig(num_elites=4, keep_elites=5)).validate()
    with pytest.raises(TypeError, match=r"unknown planner setting\(s\) \['horizn'\]; valid"):
        BootsPlanner(
            CallableTransition(lqr.dynamics, lqr.reward), lqr.q, action_spec=spec, horizn=2
        )
    with pytest.raises(AttributeError, match="PlannerSettings is gone: use PlannerConfig"):
        _ = planners.PlannerSettings  # the class PlannerConfig replaced says so
    with pytest.raises(ValueError, match="does not fit a continuous action spec"):
        BootsPlanner(
            CallableTransition(lqr.dynamics, lqr.reward),
            lqr.q,
            action_spec=spec,
            method="exhaustive",
        )


def test_a_named_search_sets_candidates_iterations_and_elites_and_refuses_a_contradiction():
    from boots_trl.planners.config import SEARCH_PRESETS, CEMConfig, PlannerConfig

    for name, (candidates, iterations, elites) in SEARCH_PRESETS.items():
        cem = CEMConfig(search=name)
        assert (cem.num_candidates, cem.num_iterations, cem.num_elites) == (
            candidates, iterations, elites,
        )  # fmt: skip
        assert cem.kept_elites == min(elites, candidates - 1)
    assert SEARCH_PRESETS["paper"] == (500, 5, 50)  # the authors' CEM stays one name away
    # a stored config (search and the values it set) loads back as it was
    assert CEMConfig(**{**CEMConfig(search="fast").__dict__}) == CEMConfig(search="fast")
    with pytest.raises(ValueError, match="num_candidates=64 contradicts search='fast'"):
        CEMConfig(search="fast", num_candidates=64)
    with pytest.raises(ValueError, match="search must be one of"):
        CEMConfig(search="quick")
    # one named search replaces another; other settings stay
    fast = PlannerConfig().with_overrides(cem={"search": "fast", "smoothing": 0.3})
    paper = fast.with_overrides(cem={"search": "paper"})
    assert (paper.cem.num_candidates, paper.cem.smoothing) == (500, 0.3)
