"""The one compatibility layer: every older form boots_trl still reads, and how.

Each JSON document boots_trl writes carries ``schema_version`` (:data:`SCHEMA_VERSION`): a
run's or a bundle's ``config.json`` (``{"schema_version", "recipe", "config"[, "bundle"]}``)
and each data file (``docs/results/*.json``, which also names its ``kind``). A document is read
through :func:`upgrade`: one at version ``n`` (no ``schema_version``: 0) passes through
``UPGRADES[n:]``, small steps ``upgrade_vN_to_vN+1(doc) -> doc`` whose docstrings say what
moved (the planner frontier's file, versioned before the others, starts at 1: the later steps
leave it as it is). The command line's moved keys come from the same tables
(:func:`moved_override`): a key that moved fails in one line naming its new place.

Also here: the command-line spellings from before the Hydra configs that still work
(:func:`sequence_override`, :func:`group_option`), the names a package no longer exports
(:func:`removed_name`), and the run-directory layouts of earlier versions that are still read
(:data:`OLD_TB_DIR`, :data:`OLD_REPLAY_COMPONENT`).

Imports nothing else of boots_trl (and no torch), so every layer may use it.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Callable
from pathlib import Path

SCHEMA_VERSION = 5  # the version every document is written at: len(UPGRADES)


class SchemaError(ValueError):
    """A document this boots_trl cannot read (a newer version, not a document); one line."""


# the data files' kinds: an ablation's results.json, training curves, the planner's frontier,
# the toy experiment's and the random MDPs' summaries
ABLATION_KIND = "boots_ablation"
CURVES_KIND = "training_curves"
FRONTIER_KIND = "planner_frontier"
TOY_KIND = "toy_boots"
Q_COMPLEXITY_KIND = "q_complexity"

# ---------------------------------------------------------------- the chain's tables
TRAINING_RECIPES = ("sac_boots", "mbsac_boots", "mbpo_boots")
ABLATION_RECIPE = "boots_ablation"
# the planner's settings when they were keys of their own (a run's eval section, the ablation's
# top level): old key -> its path in PlannerConfig
PLANNER_KEYS = {
    "horizon": "horizon",
    "objective": "objective",
    "method": "method",
    "autocast": "autocast",
    "compile": "compile",
    "num_candidates": "cem.num_candidates",
    "num_iterations": "cem.num_iterations",
    "num_elites": "cem.num_elites",
    "warm_start_std": "cem.warm_start_std",
    "action_init": "cem.action_init",
    "keep_elites": "cem.keep_elites",
}
# the ablation had all of them but the horizon, which it sets per cell (horizons=)
ABLATION_PLANNER_KEYS = {old: new for old, new in PLANNER_KEYS.items() if old != "horizon"}
# the value of each of those that meant "the run's own setting" (no override)
ABLATION_UNSET = {
    "num_candidates": 0,
    "num_iterations": 0,
    "num_elites": 0,
    "objective": "",
    "warm_start_std": "",
    "method": "",
    "action_init": "",
    "autocast": "",
    "compile": None,
    "keep_elites": None,
}
RETIRED_KEYS = ("exp_name",)  # dropped from stored configs: the output folder names the run
# presets that stood for an env: recipe -> {preset: (the env option, the preset it is now)}
ENV_PRESETS = {
    "sac_boots": {"halfcheetah": ("halfcheetah", "default"), "hopper": ("hopper", "default")},
    "mbsac_boots": {
        **{env: (env, "default") for env in ("halfcheetah", "walker2d", "ant", "humanoid")},
        "halfcheetah_cpu": ("halfcheetah", "cpu"),
    },
}


def _is_config_json(doc: dict) -> bool:
    """Whether ``doc`` is a run's or a bundle's config.json (not a data file)."""
    return "recipe" in doc and isinstance(doc.get("config"), dict) and "kind" not in doc


def _run_configs(doc: dict) -> list[tuple[str | None, dict]]:
    """``(recipe, run config)`` of every training config ``doc`` holds, to edit in place: a
    config.json's own, an ablation's ``run_configs``, a curves file's ``runs``."""
    if _is_config_json(doc):
        entries = [doc]
    elif doc.get("kind") == ABLATION_KIND and isinstance(doc.get("run_configs"), dict):
        entries = list(doc["run_configs"].values())
    elif doc.get("kind") == CURVES_KIND and isinstance(doc.get("runs"), list):
        entries = doc["runs"]
    else:
        return []
    found = []
    for entry in entries:
        if isinstance(entry, dict) and isinstance(entry.get("config"), dict):
            found.append((entry.get("recipe"), entry["config"]))
        elif isinstance(entry, dict):  # an ablation's run config stored bare
            found.append((None, entry))
    return found


def _inferred_kind(doc: dict) -> str:
    """The kind of a data file written before data files named theirs, from its keys."""
    if "rows" in doc:
        return ABLATION_KIND
    if "optimal_return" in doc:
        return TOY_KIND
    if "paper" in doc and "horizons" in doc:
        return Q_COMPLEXITY_KIND
    raise SchemaError(f"no 'kind' and not the shape of any data file (keys {sorted(doc)})")


def _nested_planner(section: dict) -> dict:
    """An eval section with its flat planner keys moved under ``planner`` / ``planner.cem``."""
    section = dict(section)
    planner = dict(section.get("planner", {}))
    for old, new in PLANNER_KEYS.items():
        if old not in section:
            continue
        value = section.pop(old)
        if old == "autocast":
            value = value or None  # "" meant float32, today's None
        if new.startswith("cem."):
            planner.setdefault("cem", {})[new.removeprefix("cem.")] = value
        else:
            planner[new] = value
    section["planner"] = planner
    return section


def _is_unset(key: str, value: object) -> bool:
    """Whether an old ablation key held its "the run's own" value (``compile: false`` and
    ``keep_elites: 0`` are settings, not the unset ``null``)."""
    unset = ABLATION_UNSET[key]
    return value is None if unset is None else type(value) is type(unset) and value == unset


def _override_text(key: str, value: object) -> str:
    """``cem.keep_elites=5`` for one old ablation key (its value as the command line has it)."""
    if key == "autocast" and value == "float32":
        value = None  # float32 was no autocast, today's null
    text = "null" if value is None else str(value).lower() if isinstance(value, bool) else value
    return f"{ABLATION_PLANNER_KEYS[key]}={text}"


# ---------------------------------------------------------------- the upgrade chain
def upgrade_v0_to_v1(doc: dict) -> dict:
    """Data files name their kind (boots_ablation, toy_boots, q_complexity) as the rest did."""
    if not _is_config_json(doc) and "kind" not in doc:
        doc["kind"] = _inferred_kind(doc)
    return doc


def upgrade_v1_to_v2(doc: dict) -> dict:
    """Run configs: eval.<planner key> moved to eval.planner.<key> (CEM's to eval.planner.cem)."""
    for _, config in _run_configs(doc):
        if isinstance(config.get("eval"), dict) and set(config["eval"]) & set(PLANNER_KEYS):
            config["eval"] = _nested_planner(config["eval"])
    return doc


def upgrade_v2_to_v3(doc: dict) -> dict:
    """Ablation configs: its own planner keys (num_candidates, ...) moved into ``planner``."""
    config = doc.get("config")
    if doc.get("kind") != ABLATION_KIND or not isinstance(config, dict):
        return doc
    old = {k: config.pop(k) for k in ABLATION_PLANNER_KEYS if k in config}
    given = [_override_text(k, v) for k, v in old.items() if not _is_unset(k, v)]
    if old:
        config["planner"] = [*config.get("planner", []), *given]
    return doc


def upgrade_v3_to_v4(doc: dict) -> dict:
    """Configs: exp_name retired (the output folder names the run); dropped."""
    configs = [config for _, config in _run_configs(doc)]
    if not _is_config_json(doc) and isinstance(doc.get("config"), dict):
        configs.append(doc["config"])
    for config in configs:
        for key in RETIRED_KEYS:
            config.pop(key, None)
    return doc


def upgrade_v4_to_v5(doc: dict) -> dict:
    """Run configs: presets named after an env retired; preset=halfcheetah is preset=default."""
    for recipe, config in _run_configs(doc):
        moved = ENV_PRESETS.get(recipe or "", {}).get(config.get("preset"))
        if moved is not None:
            config["preset"] = moved[1]
    return doc


UPGRADES: list[Callable[[dict], dict]] = [
    upgrade_v0_to_v1,
    upgrade_v1_to_v2,
    upgrade_v2_to_v3,
    upgrade_v3_to_v4,
    upgrade_v4_to_v5,
]


def schema_version(doc: dict, where: str = "the document") -> int:
    """The ``schema_version`` ``doc`` was written at (0 when it has none), checked readable."""
    version = doc.get("schema_version", 0)
    if isinstance(version, bool) or not isinstance(version, int) or version < 0:
        raise SchemaError(f"{where}: schema_version must be an int >= 0, got {version!r}")
    if version > SCHEMA_VERSION:
        raise SchemaError(
            f"{where} was written by a newer boots_trl (schema_version {version}; this one "
            f"reads up to {SCHEMA_VERSION}): update boots_trl to read it"
        )
    return version


def upgrade(doc: object, where: str = "the document") -> dict:
    """``doc`` (a config.json or a data file) in today's form, at :data:`SCHEMA_VERSION`; the
    original is left as it is. ``SchemaError`` (one line, naming ``where``) otherwise."""
    if not isinstance(doc, dict):
        raise SchemaError(f"{where} holds a JSON object, got {type(doc).__name__}")
    version = schema_version(doc, where)
    doc = copy.deepcopy(doc)
    try:
        for step in UPGRADES[version:]:
            doc = step(doc)
    except SchemaError as error:
        raise SchemaError(f"{where}: {error}") from None
    return stamp(doc, doc.get("kind"))


def stamp(payload: dict, kind: str | None = None) -> dict:
    """``payload`` as it is written today: ``kind`` (when given), then ``schema_version``."""
    rest = {k: v for k, v in payload.items() if k not in ("kind", "schema_version")}
    head = {"kind": kind} if kind is not None else {}
    return {**head, "schema_version": SCHEMA_VERSION, **rest}


def upgrade_run_config(config: dict, recipe: str | None = None) -> dict:
    """A bare run config (a checkpoint's, no version of its own) in today's keys."""
    return upgrade({"recipe": recipe, "config": config}, "the run config")["config"]


def load_json(path: str | Path) -> object:
    """The JSON in ``path``; ``SchemaError`` naming the file when it cannot be read as JSON."""
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as error:
        raise SchemaError(f"{path} cannot be read ({error})") from None
    try:
        return json.loads(text)
    except ValueError as error:
        raise SchemaError(f"{path} is not valid JSON ({error})") from None


def load_data_file(path: str | Path) -> dict:
    """A data file (``docs/results/*.json``) in today's form; ``SchemaError`` naming it."""
    return upgrade(load_json(path), str(path))


# ---------------------------------------------------------------- the command line
def moved_keys(recipe: str) -> dict[str, str]:
    """``{old dotted key: new dotted key}`` of ``recipe``'s command line (the chain's tables)."""
    if recipe in TRAINING_RECIPES:
        return {f"eval.{old}": f"eval.planner.{new}" for old, new in PLANNER_KEYS.items()}
    if recipe == ABLATION_RECIPE:
        return {old: f"planner.{new}" for old, new in ABLATION_PLANNER_KEYS.items()}
    return {}


def moved_override(recipe: str, key: str, option: str | None = None) -> str | None:
    """The one-line refusal of ``key`` (a config group's ``key=option``) of ``recipe`` when it
    moved, naming what to give instead; ``None`` when it did not move."""
    if option is None:
        new = moved_keys(recipe).get(key)
        return None if new is None else f"{key!r} has moved: give {new}=... instead"
    if key != "preset" or option not in ENV_PRESETS.get(recipe, {}):
        return None
    env, preset = ENV_PRESETS[recipe][option]
    now = f"env={env}" + ("" if preset == "default" else f" preset={preset}")
    return f"'preset={option}' has moved: give {now} instead"


def sequence_override(key: str, value: str, multirun: bool) -> str | None:
    """``horizons=[1,2,4]`` for a sequence given without brackets (``horizons=1,2,4``,
    ``baselines=``) outside multirun, where ``a,b`` is a sweep; ``None`` when bracketed."""
    return None if multirun or value.startswith("[") else f"{key}=[{value}]"


def group_option(option: str, options: list[str]) -> str:
    """The group option ``option`` names: ``HalfCheetah`` or ``HalfCheetah-v5`` (the env's
    name) selects ``halfcheetah``; a listed option is itself."""
    return option if option in options else option.lower().removesuffix("-v5")


# ---------------------------------------------------------------- Python names
# names a package no longer exports: package -> {name: what replaced it}
REMOVED_NAMES = {
    "boots_trl.planners": {
        "PlannerSettings": "PlannerConfig (planner.config holds the resolved settings)"
    },
    "boots_trl.agents": {
        old: f"{new} (the toy experiments' MBPO; the MuJoCo MBPO is agents.branched)"
        for old, new in (
            ("MBPOConfig", "ToyMBPOConfig"),
            ("MBPOAgent", "ToyMBPOAgent"),
            ("make_mbpo", "make_toy_mbpo"),
            ("mbpo_iteration", "toy_mbpo_iteration"),
        )
    },
}


def removed_name(package: str, name: str) -> str | None:
    """What replaced ``package.name``, a name the package no longer exports, or ``None``."""
    return REMOVED_NAMES.get(package, {}).get(name)


# ---------------------------------------------------------------- run directories
# runs started before the TensorBoard events moved into the run directory kept them in
# <run_dir>/tb: such a run keeps writing there when resumed
OLD_TB_DIR = "tb"
# checkpoints written before FilledReplayBuffer (component "replay") and checksums held
# TorchRL's full-capacity replay dump under this name: restored when present, never written
OLD_REPLAY_COMPONENT = "replay_buffer"


# ---------------------------------------------------------------- data files, as a page reads them
PUBLIC_REFERENCES_KIND = "public_references"  # hand-collected public numbers, with sources
DATA_KINDS = (ABLATION_KIND, CURVES_KIND, FRONTIER_KIND, TOY_KIND, Q_COMPLEXITY_KIND,
              PUBLIC_REFERENCES_KIND)  # fmt: skip


def upgrade_data_file(doc: object, where: str = "the data file") -> dict:
    """A data file in today's form (:func:`upgrade`) of a kind the results page reads;
    ``SchemaError`` naming ``where`` otherwise."""
    doc = upgrade(doc, where)
    if doc.get("kind") not in DATA_KINDS:
        raise SchemaError(
            f"{where}: kind={doc.get('kind')!r} is not a data file the results page reads "
            f"(one of {', '.join(DATA_KINDS)})"
        )
    return doc
