"""Older forms of what boots_trl writes, upgraded on load in one chain per format.

Data files (``docs/results/*.json``): version 1 declares ``kind`` and ``schema_version``;
version 0 (no ``schema_version``) is recognised by its shape."""

from __future__ import annotations

from boots_trl.config import ConfigError

DATA_SCHEMA_VERSION = 1
DATA_KINDS = (
    "boots_ablation",
    "training_curves",
    "planner_frontier",
    "public_references",
    "q_complexity",
    "toy_boots",
)


def data_kind_of_shape(data: dict) -> str | None:
    """The kind a version-0 data file's keys give, or ``None``."""
    if "kind" in data:
        return data["kind"]
    if "rows" in data and "summary" in data:
        return "boots_ablation"
    if "horizons" in data and "paper" in data:
        return "q_complexity"
    if "table" in data and "optimal_return" in data:
        return "toy_boots"
    return None


def upgrade_data_v0_to_v1(data: dict, where: str) -> dict:
    """Version 0 -> 1: the ``kind`` (from the file's shape) and ``schema_version`` recorded."""
    kind = data_kind_of_shape(data)
    if kind is None:
        raise ConfigError(
            f"{where}: a data file without a kind, and its keys ({', '.join(sorted(data)[:6])}) "
            f"are none of the known kinds ({', '.join(DATA_KINDS)})"
        )
    return {"kind": kind, "schema_version": 1, **{k: v for k, v in data.items() if k != "kind"}}


DATA_UPGRADES = {0: upgrade_data_v0_to_v1}  # version -> the step to the next one


def upgrade_data_file(data: dict, where: str = "data file") -> dict:
    """``data`` in the current data-file schema (each older version's step applied in turn);
    a newer version or an unknown kind fails in one line naming the file."""
    version = data.get("schema_version", 0)
    if not isinstance(version, int) or version > DATA_SCHEMA_VERSION:
        raise ConfigError(
            f"{where}: schema_version={version!r}; this boots_trl reads data files up to "
            f"version {DATA_SCHEMA_VERSION} (upgrade boots_trl)"
        )
    while version < DATA_SCHEMA_VERSION:
        data = DATA_UPGRADES[version](data, where)
        version = data["schema_version"]
    if data.get("kind") not in DATA_KINDS:
        raise ConfigError(
            f"{where}: kind={data.get('kind')!r} is not a data file this page reads "
            f"(one of {', '.join(DATA_KINDS)})"
        )
    return data


def data_file_header(kind: str) -> dict:
    """The first keys of a data file written now: ``{"kind": ..., "schema_version": ...}``."""
    if kind not in DATA_KINDS:
        raise ValueError(f"kind={kind!r}: one of {', '.join(DATA_KINDS)}")
    return {"kind": kind, "schema_version": DATA_SCHEMA_VERSION}
