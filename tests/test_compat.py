"""The compatibility layer (`boots_trl/compat.py`): every older config.json and data file (a
fixture each, under tests/fixtures/) loads through the one upgrade chain into today's form, and
every key that moved fails on the command line in one line naming its new place."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from boots_trl import compat
from boots_trl.compat import SCHEMA_VERSION, UPGRADES, SchemaError, load_data_file, upgrade
from boots_trl.config import (
    ConfigError,
    config_from_dict,
    config_groups,
    config_to_dict,
    field_type,
    normalize_overrides,
)
from boots_trl.experiments.ablation_config import AblationConfig, check_results, read_results
from boots_trl.experiments.frontier_config import FrontierConfig
from boots_trl.experiments.q_complexity_config import QComplexityConfig
from boots_trl.experiments.toy_config import ToyBootsConfig
from boots_trl.planners import CEMConfig, PlannerConfig
from boots_trl.training.config import MbpoBootsConfig, MbsacBootsConfig, SacBootsConfig
from boots_trl.training.run_dir import read_config_json

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = Path(__file__).resolve().parent / "fixtures"
CONFIGS = {
    "sac_boots": SacBootsConfig,
    "mbsac_boots": MbsacBootsConfig,
    "mbpo_boots": MbpoBootsConfig,
}
ALL_FIXTURES = sorted(p.relative_to(FIXTURES).as_posix() for p in FIXTURES.glob("*/*.json"))


def _fixture(name: str) -> dict:
    return json.loads((FIXTURES / name).read_text())


def test_the_chain_is_one_small_step_per_version():
    assert len(UPGRADES) == SCHEMA_VERSION
    for version, step in enumerate(UPGRADES):
        assert step.__name__ == f"upgrade_v{version}_to_v{version + 1}"
        assert step.__doc__ and "\n" not in step.__doc__.strip()  # one line: what moved


def test_every_older_version_has_a_fixture():
    versions = {int(re.match(r"v(\d+)_", Path(name).name)[1]) for name in ALL_FIXTURES}
    assert versions and max(versions) < SCHEMA_VERSION
    assert {"config_json", "data_files"} == {Path(name).parent.name for name in ALL_FIXTURES}


@pytest.mark.parametrize("name", ALL_FIXTURES)
def test_each_fixture_loads_into_todays_form(name):
    old = _fixture(name)
    doc = upgrade(old, name)
    assert doc["schema_version"] == SCHEMA_VERSION and list(doc)[0] in ("kind", "schema_version")
    assert upgrade(doc) == doc  # today's form passes the chain unchanged
    assert _fixture(name) == old  # the original is left as it was
    if name.startswith("config_json/"):
        assert "kind" not in doc
        config_from_dict(CONFIGS[doc["recipe"]], doc["config"])  # every key is today's
    else:
        assert list(doc)[:2] == ["kind", "schema_version"]


def test_a_run_config_with_the_flat_eval_section_exp_name_and_an_env_preset():
    name = "config_json/v0_sac_boots_flat_eval.json"
    old = _fixture(name)["config"]
    cfg = config_from_dict(SacBootsConfig, upgrade(_fixture(name))["config"])
    cem = CEMConfig(num_candidates=500, num_iterations=5, num_elites=50, keep_elites=50)
    planner = PlannerConfig(horizon=4, objective="paper", method="cem_noise", cem=cem)
    assert cfg.eval.planner == planner and cfg.eval.planner.autocast is None  # "" was float32
    assert cfg.eval.interval == old["eval"]["interval"] and not cfg.eval.boots
    assert cfg.preset == "default" and cfg.env == "HalfCheetah"  # preset=halfcheetah's meaning
    assert "exp_name" in old and cfg.run_dir == old["run_dir"]


def test_a_config_json_is_read_through_the_chain(tmp_path):
    shutil.copy(FIXTURES / "config_json/v0_sac_boots_flat_eval.json", tmp_path / "config.json")
    stored = read_config_json(tmp_path / "config.json")
    assert stored == upgrade(_fixture("config_json/v0_sac_boots_flat_eval.json"))
    (tmp_path / "config.json").write_text(json.dumps({**stored, "schema_version": 99}))
    with pytest.raises(ConfigError, match=r"newer boots_trl \(schema_version 99; this one reads"):
        read_config_json(tmp_path / "config.json")


def test_a_bundle_config_keeps_its_bundle_section_and_drops_the_cpu_preset():
    old = _fixture("config_json/v0_mbsac_boots_bundle.json")
    doc = upgrade(old)
    assert doc["bundle"] == old["bundle"] and doc["config"]["preset"] == "cpu"
    cfg = config_from_dict(MbsacBootsConfig, doc["config"])
    assert cfg.env == "HalfCheetah" and cfg.eval.planner.cem.num_candidates == 500


def test_an_ablation_with_planner_keys_of_its_own(tmp_path):
    name = "data_files/v0_boots_ablation.json"
    doc = upgrade(_fixture(name))
    assert doc["kind"] == "boots_ablation"
    # "" / 0 / null meant the run's own setting; false and 0 where null meant that are settings
    assert doc["config"]["planner"] == [
        "autocast=null",
        "compile=false",
        "cem.num_candidates=128",
        "cem.keep_elites=0",
    ]
    cfg = config_from_dict(AblationConfig, doc["config"])
    assert cfg.planner == tuple(doc["config"]["planner"]) and cfg.horizons == (1, 2, 4, 8, 16)
    check_results(doc, name)
    (run,) = doc["run_configs"].values()
    assert config_from_dict(MbsacBootsConfig, run["config"]).eval.planner.horizon == 4
    shutil.copy(FIXTURES / name, tmp_path / "results.json")
    assert read_results(tmp_path / "results.json", "merge") == doc


def test_the_other_data_files():
    curves = load_data_file(FIXTURES / "data_files/v0_training_curves.json")
    (run,) = curves["runs"]
    assert curves["kind"] == "training_curves" and run["config"]["preset"] == "default"
    config_from_dict(SacBootsConfig, run["config"])
    q = load_data_file(FIXTURES / "data_files/v0_q_complexity.json")
    assert q["kind"] == "q_complexity" and "exp_name" not in q["config"]
    assert config_from_dict(QComplexityConfig, q["config"]).horizons == (10, 11)
    toy = load_data_file(FIXTURES / "data_files/v0_toy_boots.json")
    assert toy["kind"] == "toy_boots" and config_from_dict(ToyBootsConfig, toy["config"]).seeds
    frontier = load_data_file(FIXTURES / "data_files/v1_planner_frontier.json")
    assert frontier["kind"] == "planner_frontier"
    assert frontier["agents"] == _fixture("data_files/v1_planner_frontier.json")["agents"]
    config_from_dict(FrontierConfig, frontier["agents"][0]["config"])


def test_every_committed_data_file_loads():
    for path in sorted((ROOT / "docs/results").glob("*.json")):
        doc = load_data_file(path)
        assert doc["schema_version"] == SCHEMA_VERSION and isinstance(doc["kind"], str), path


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        ([1], "holds a JSON object, got list"),
        ({"schema_version": "2"}, r"schema_version must be an int >= 0, got '2'"),
        ({"schema_version": SCHEMA_VERSION + 1, "kind": "x"}, "written by a newer boots_trl"),
        ({"numbers": [1]}, r"no 'kind' and not the shape of any data file \(keys \['numbers'\]\)"),
    ],
)
def test_what_the_chain_cannot_read_is_one_line(doc, message):
    with pytest.raises(SchemaError, match=message) as error:
        upgrade(doc, "x.json")
    assert "\n" not in str(error.value) and str(error.value).startswith("x.json")


def test_stamp_puts_kind_and_version_first():
    written = compat.stamp({"rows": [], "schema_version": 0, "kind": "old"}, "boots_ablation")
    assert written == {"kind": "boots_ablation", "schema_version": SCHEMA_VERSION, "rows": []}
    assert list(written) == ["kind", "schema_version", "rows"]


def test_a_config_written_today_is_unchanged():
    for recipe, cls in CONFIGS.items():
        today = config_to_dict(cls())
        assert compat.upgrade_run_config(today, recipe) == today
    ablation = compat.stamp({"config": config_to_dict(AblationConfig()), "rows": []}, "x")
    assert upgrade(ablation) == ablation


# ---------------------------------------------------------------- the command line
@pytest.mark.parametrize("recipe", [*compat.TRAINING_RECIPES, compat.ABLATION_RECIPE])
def test_every_moved_key_fails_in_one_line_naming_a_key_that_exists(recipe):
    cls = CONFIGS.get(recipe, AblationConfig)
    groups = config_groups(ROOT / "recipes/configs" / recipe)
    moved = compat.moved_keys(recipe)
    assert moved
    for old, new in moved.items():
        with pytest.raises(ConfigError) as error:
            normalize_overrides(cls, [f"{old}=1"], groups, False, recipe)
        assert str(error.value) == f"{old!r} has moved: give {new}=... instead"
        with pytest.raises(ConfigError, match="unknown config key"):
            field_type(cls, old.split("."))  # the old key is gone from the schema
        if recipe == compat.ABLATION_RECIPE:  # a planner override: planner.cem.keep_elites=0
            field_type(PlannerConfig, new.removeprefix("planner.").split("."))
        else:
            field_type(cls, new.split("."))


@pytest.mark.parametrize("recipe", sorted(compat.ENV_PRESETS))
def test_every_env_preset_fails_in_one_line_naming_the_env(recipe):
    groups = config_groups(ROOT / "recipes/configs" / recipe)
    for option, (env, preset) in compat.ENV_PRESETS[recipe].items():
        assert option not in groups["preset"] and env in groups["env"]
        assert preset in groups["preset"]
        with pytest.raises(ConfigError) as error:
            normalize_overrides(CONFIGS[recipe], [f"preset={option}"], groups, False, recipe)
        message = str(error.value)
        assert message.startswith(f"'preset={option}' has moved: give env={env}")
        assert ("preset=" + preset in message) == (preset != "default")


def test_the_spellings_from_before_the_hydra_configs():
    assert compat.sequence_override("horizons", "1,2,4", multirun=False) == "horizons=[1,2,4]"
    assert compat.sequence_override("baselines", "", multirun=False) == "baselines=[]"
    assert compat.sequence_override("horizons", "1,2", multirun=True) is None  # a sweep
    assert compat.sequence_override("horizons", "[1,2]", multirun=False) is None
    envs = ["halfcheetah", "hopper"]
    assert [compat.group_option(o, envs) for o in ("HalfCheetah-v5", "Hopper", "hopper")] == [
        "halfcheetah",
        "hopper",
        "hopper",
    ]


def test_names_a_package_no_longer_exports_say_what_replaced_them():
    from boots_trl import agents, planners

    with pytest.raises(AttributeError, match="boots_trl.planners.PlannerSettings is gone: use"):
        _ = planners.PlannerSettings
    with pytest.raises(AttributeError, match="agents.make_mbpo is gone: use make_toy_mbpo"):
        _ = agents.make_mbpo
    with pytest.raises(AttributeError, match="has no attribute 'nothing'"):
        _ = agents.nothing
