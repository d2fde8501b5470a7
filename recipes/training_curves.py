"""Training curves of saved runs as a data file for the results page.

Reads each run directory's TensorBoard events (evaluation returns, the critic loss) and
writes one JSON data file with its provenance; ``python recipes/report.py`` renders it.

    python recipes/training_curves.py out=docs/results/mbsac_humanoid_training.json \
        runs=[outputs/headline/mbsac_humanoid_s0,outputs/headline/mbsac_humanoid_s1]
"""

from __future__ import annotations

from pathlib import Path

from boots_trl.config import compose_config, run_cli
from boots_trl.experiments.curves import CurvesConfig, collect, validate

NAME = "training_curves"
CONFIG_DIR = Path(__file__).resolve().parent / "configs" / NAME


def resolve_config(overrides: list[str]) -> CurvesConfig:
    """The validated config for ``key=value`` overrides (tests, notebooks)."""
    return validate(compose_config(CurvesConfig, NAME, CONFIG_DIR, overrides))


def main(cfg: CurvesConfig) -> dict:
    """Write the data file; print what it holds."""
    payload = collect(cfg)
    runs = ", ".join(f"{r['run']} ({r['frames']} steps)" for r in payload["runs"])
    print(f"{NAME}: wrote {cfg.out}: {runs}")
    return payload


if __name__ == "__main__":
    run_cli(NAME, CurvesConfig, validate, main, CONFIG_DIR, dir_key="out")
