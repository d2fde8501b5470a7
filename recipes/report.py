"""Regenerate the results page from its data files: ``docs/results.md`` from ``docs/results/``.

Every table on the page is computed from a committed data file (per-episode returns, the
resolved config, the commit, the machine, the wall time); the figures drawn from data are
redrawn. ``check=true`` writes nothing and exits non-zero, naming the first line that differs,
when the committed page is not what the data give (the default test suite runs it).

    python recipes/report.py
    python recipes/report.py check=true
"""

from __future__ import annotations

from pathlib import Path

from boots_trl.config import compose_config, run_cli
from boots_trl.report import ReportConfig, run, validate

NAME = "report"
CONFIG_DIR = Path(__file__).resolve().parent / "configs" / NAME


def resolve_config(overrides: list[str]) -> ReportConfig:
    """The validated config for ``key=value`` overrides (tests, notebooks)."""
    return validate(compose_config(ReportConfig, NAME, CONFIG_DIR, overrides))


def main(cfg: ReportConfig) -> dict:
    """Write or check the page; print what was done."""
    result = run(cfg)
    if result["checked"]:
        print(f"{NAME}: {cfg.page} is what {cfg.results_dir} gives")
    else:
        print(f"{NAME}: wrote {cfg.page} and {len(result['figures'])} figure(s)")
    return result


if __name__ == "__main__":
    run_cli(NAME, ReportConfig, validate, main, CONFIG_DIR, dir_key="results_dir")
