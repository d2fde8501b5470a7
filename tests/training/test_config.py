"""The training configs (`boots_trl/training/config.py`): the evaluation's planner and
ensemble settings and non-finite numbers are refused by name before anything is built."""

from __future__ import annotations

from pathlib import Path

import pytest

from boots_trl.config import compose_config


def test_eval_planner_method_and_action_init_are_checked():
    """``eval.planner.method`` / ``cem.action_init`` mistakes are refused by name before
    training, checked for a SAC agent (continuous actions with a policy)."""
    from boots_trl.config import ConfigError
    from boots_trl.planners import CEMConfig, PlannerConfig
    from boots_trl.training.config import EvalConfig, validate_eval

    def with_planner(**settings):
        return EvalConfig(planner=PlannerConfig(**settings))

    with pytest.raises(ConfigError, match="eval.planner.method must be one of"):
        validate_eval(with_planner(method="exhaustive"))
    with pytest.raises(ConfigError, match="eval.planner.cem.action_init='policy' needs"):
        validate_eval(with_planner(cem=CEMConfig(action_init="policy")))
    with pytest.raises(ConfigError, match="eval.planner.cem.action_init must be one of"):
        validate_eval(with_planner(method="cem_action", cem=CEMConfig(action_init="zero")))
    validate_eval(with_planner(method="cem_action", cem=CEMConfig(action_init="policy")))


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("sac.lr=nan", r"sac.lr must be a finite number, got nan"),
        ("updates_per_frame=inf", r"updates_per_frame must be a finite number, got inf"),
        ("model.lr=-inf", r"model.lr must be a finite number, got -inf"),
        ("run_dir=''", r"run_dir must name a directory, got ''"),
    ],
)
def test_non_finite_numbers_are_refused_before_anything_is_built(override, message):
    """NaN and inf pass checks like ``lr <= 0``; the whole config is checked for them first
    (and an empty run_dir, which would train into the working directory)."""
    from boots_trl.config import ConfigError
    from boots_trl.training.config import SacBootsConfig, validate_sac_boots

    recipe_dir = Path(__file__).resolve().parents[2] / "recipes" / "configs" / "sac_boots"
    cfg = compose_config(SacBootsConfig, "sac_boots", recipe_dir, [override])
    with pytest.raises(ConfigError, match=message):
        validate_sac_boots(cfg)


def test_ensemble_planning_config_is_checked():
    from tests.conftest import load_recipe

    sac = load_recipe("sac_boots")
    with pytest.raises(ValueError, match="needs an ensemble model"):
        sac.resolve_config(["eval.ensemble_planning=min"])
    with pytest.raises(ValueError, match="eval.ensemble_planning must be one of"):
        sac.resolve_config(["eval.ensemble_planning=median", "model.kind=ensemble"])
    cfg = sac.resolve_config(["eval.ensemble_planning=lcb", "model.kind=ensemble"])
    assert cfg.eval.ensemble_planning == "lcb"
