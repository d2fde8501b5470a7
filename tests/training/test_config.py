"""The training configs (`boots_trl/training/config.py`): the evaluation's planner and
ensemble settings and non-finite numbers are refused by name before anything is built; an
older run's flat eval section migrates; the planner's defaults are written once."""

from __future__ import annotations

import json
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


def test_a_config_json_with_the_older_flat_eval_section_loads_into_eval_planner():
    """Run directories written while the planner's settings were ``eval.horizon``,
    ``eval.num_candidates``, ... load with them under ``eval.planner`` (``autocast: ""`` as
    ``None``), and resume against today's config of the same settings."""
    from boots_trl.compat import upgrade_run_config
    from boots_trl.config import config_to_dict
    from boots_trl.planners import CEMConfig, PlannerConfig
    from boots_trl.training.algorithms import read_config
    from boots_trl.training.config import MbsacBootsConfig
    from boots_trl.training.run_dir import check_resume_compatible

    cfg = MbsacBootsConfig(env="Humanoid")
    stored = config_to_dict(cfg)
    stored["eval"] = {
        **{k: v for k, v in stored["eval"].items() if k != "planner"},
        "horizon": 2, "num_candidates": 64, "num_iterations": 3, "num_elites": 8,
        "objective": "paper", "warm_start_std": "carry", "method": "cem_noise",
        "action_init": "centre", "autocast": "", "compile": False, "keep_elites": 0,
    }  # fmt: skip
    run_dir = Path("run")
    run_dir.mkdir()
    (run_dir / "config.json").write_text(json.dumps({"recipe": "mbsac_boots", "config": stored}))
    recipe, loaded = read_config(run_dir)
    cem = CEMConfig(num_candidates=64, num_iterations=3, num_elites=8, warm_start_std="carry",
                    keep_elites=0)  # fmt: skip
    want = PlannerConfig(horizon=2, method="cem_noise", cem=cem, autocast=None, compile=False)
    assert recipe == "mbsac_boots" and loaded.eval.planner == want
    check_resume_compatible(cfg, recipe, run_dir)  # no planner key is fixed for a resume
    today = config_to_dict(cfg)
    assert upgrade_run_config(today, "mbsac_boots") == today  # today's: as is


def test_a_config_json_without_the_sac_learning_rates_loads_with_sac_lr():
    """A run directory from before ``sac.qvalue_lr`` / ``sac.alpha_lr`` existed loads with
    both None (``sac.lr`` for every optimiser) and resumes against today's defaults."""
    from boots_trl.config import config_to_dict
    from boots_trl.training.algorithms import read_config
    from boots_trl.training.config import SacBootsConfig
    from boots_trl.training.run_dir import check_resume_compatible

    cfg = SacBootsConfig()
    stored = config_to_dict(cfg)
    stored["sac"] = {k: v for k, v in stored["sac"].items() if k not in ("qvalue_lr", "alpha_lr")}
    run_dir = Path("old_run")
    run_dir.mkdir()
    (run_dir / "config.json").write_text(json.dumps({"recipe": "sac_boots", "config": stored}))
    recipe, loaded = read_config(run_dir)
    assert recipe == "sac_boots" and loaded == cfg
    assert loaded.sac.qvalue_lr is None and loaded.sac.alpha_lr is None
    check_resume_compatible(cfg, recipe, run_dir)


def test_the_planner_defaults_are_written_once():
    """The recipes' planner is the library's ``PlannerConfig()`` (no default repeated in
    ``EvalConfig``), and no other config class declares a planner setting of its own."""
    import dataclasses as dc

    from boots_trl.experiments.ablation_config import AblationConfig
    from boots_trl.planners import CEMConfig, PlannerConfig
    from boots_trl.training.config import EvalConfig

    assert EvalConfig().planner == PlannerConfig()
    planner_names = {f.name for f in dc.fields(PlannerConfig)} | {
        f.name for f in dc.fields(CEMConfig)
    }
    for cls in (EvalConfig, AblationConfig):
        repeated = planner_names & {f.name for f in dc.fields(cls)} - {"planner"}
        assert not repeated, (cls.__name__, repeated)
