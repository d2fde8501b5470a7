"""Put a data file where the results page reads it: upgraded to the current schema, an
ablation's summary recomputed from its rows (by this boots_trl's statistics), its paths made
portable (relative to the repo or to a ``RUNS`` folder), written atomically.

    python -m boots_trl.report.publish RUNS/merged/results.json docs/results/<name>.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from boots_trl.compat import ABLATION_KIND, SchemaError, upgrade_data_file
from boots_trl.config import ConfigError
from boots_trl.provenance import portable_paths


def publish(source: str | Path, target: str | Path) -> Path:
    """Write ``source``'s data as the data file ``target``; the path written."""
    from boots_trl.training.run_dir import write_atomic

    try:
        data = upgrade_data_file(json.loads(Path(source).read_text()), str(source))
    except SchemaError as error:
        raise ConfigError(str(error)) from None
    except (OSError, ValueError) as error:
        raise ConfigError(f"{source}: cannot be read as a data file ({error})") from None
    if data["kind"] == ABLATION_KIND:  # the page recomputes it: stored, it must agree
        from boots_trl.experiments.ablation import summarise
        from boots_trl.experiments.ablation_config import check_results

        check_results(data, str(source))
        data["summary"] = summarise(data["rows"])
    data = portable_paths(data)
    Path(target).parent.mkdir(parents=True, exist_ok=True)
    write_atomic(Path(target), json.dumps(data, indent=1) + "\n")
    return Path(target)


def main(argv: list[str]) -> int:
    """``SOURCE TARGET``: publish one file; a bad one is one line on stderr, exit 2."""
    if len(argv) != 2:
        print("usage: python -m boots_trl.report.publish SOURCE TARGET", file=sys.stderr)
        return 2
    try:
        print(f"published {publish(*argv)}")
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
