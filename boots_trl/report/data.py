"""The page's data files: loaded, upgraded to the current schema, checked, and named by kind.

Every data file under ``docs/results/`` declares a ``kind`` (which section reads it) and a
``schema_version``; a file written before either was recorded is upgraded on load
(:func:`boots_trl.compat.upgrade_data_file`, the one upgrade chain)."""

from __future__ import annotations

import json
import math
from pathlib import Path

from boots_trl.compat import SchemaError, upgrade_data_file
from boots_trl.config import ConfigError
from boots_trl.provenance import shown_command


def load_results(results_dir: str | Path) -> dict[str, dict]:
    """``{file stem: payload}`` for every data file, upgraded (``ConfigError`` naming a bad one)."""
    from boots_trl.experiments.ablation_config import check_results

    results = {}
    for path in sorted(Path(results_dir).glob("*.json")):
        try:
            data = json.loads(path.read_text())
        except (ValueError, UnicodeDecodeError) as error:
            raise ConfigError(f"{path}: not valid JSON ({error})") from None
        if not isinstance(data, dict):
            raise ConfigError(f"{path}: a data file holds a JSON object, got {type(data).__name__}")
        try:
            results[path.stem] = data = upgrade_data_file(data, str(path))
        except SchemaError as error:
            raise ConfigError(str(error)) from None
        if data["kind"] == "boots_ablation":  # the rows every table is computed from
            check_results(data, str(path))
    return results


def of_kind(results: dict[str, dict], kind: str) -> dict[str, dict]:
    """The data files of one kind, by name."""
    return {name: data for name, data in results.items() if data["kind"] == kind}


def same_number(stored: object, computed: object) -> bool:
    """Equal, numbers to 1e-9 relative (a float's last bits may differ across machines)."""
    if isinstance(computed, bool) or not isinstance(computed, (int, float)):
        return stored == computed
    if isinstance(stored, bool) or not isinstance(stored, (int, float)):
        return False
    return math.isclose(stored, computed, rel_tol=1e-9, abs_tol=1e-12) or (
        math.isnan(stored) and math.isnan(computed)
    )


def stale_summary(name: str, data: dict) -> str | None:
    """Where an ablation file's stored ``summary`` is not what its rows give (recomputed,
    compared to 1e-9 relative), else ``None``."""
    from boots_trl.experiments.ablation import summarise

    stored = {(s.get("variant"), s.get("k")): s for s in data["summary"]}
    for row in summarise(data["rows"]):
        old = stored.pop((row["variant"], row["k"]), None)
        if old is None:
            return f"{name}.json: its summary lacks {row['variant']} k={row['k']}"
        for key, value in row.items():
            if not same_number(old.get(key), value):
                return (
                    f"{name}.json: summary {row['variant']} k={row['k']} {key} is "
                    f"{old.get(key)!r}, its rows give {value!r}"
                )
    if stored:
        variant, k = next(iter(stored))
        return f"{name}.json: its summary has {variant} k={k}, its rows none"
    return None


def stale_summaries(results: dict[str, dict], results_dir: str | Path) -> str | None:
    """The first ablation data file whose stored summary is not what its rows give."""
    for name, data in of_kind(results, "boots_ablation").items():
        stale = stale_summary(name, data)
        if stale is not None:
            return f"{results_dir}/{stale}"
    return None


def commands_of(provenance: dict) -> list[str]:
    """The commands behind a data file's rows, portable: a resumed ablation's earlier ones first."""
    earlier = provenance.get("resumed_from", [])
    commands = [c for p in earlier for c in commands_of(p)] + [provenance.get("command", "?")]
    return [shown_command(c) for c in commands]


def agents_kept(rows: list[dict]) -> bool:
    """Whether every row names the evaluation bundle its agent can be re-evaluated from."""
    return all(r.get("agent") for r in rows)
