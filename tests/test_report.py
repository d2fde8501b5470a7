"""The results page is what its data files give: no hand-typed number survives."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from boots_trl.config import ConfigError
from boots_trl.experiments.report import ReportConfig, first_difference, render, run

ROOT = Path(__file__).resolve().parents[1]


def test_committed_results_page_is_what_the_data_files_give():
    result = run(
        ReportConfig(
            results_dir=str(ROOT / "docs" / "results"), page=str(ROOT / "docs" / "results.md"),
            check=True,
        )
    )  # fmt: skip
    assert result["checked"]


def test_check_names_the_first_line_that_differs(tmp_path):
    results = tmp_path / "results"
    shutil.copytree(ROOT / "docs" / "results", results)
    page = tmp_path / "results.md"
    run(ReportConfig(results_dir=str(results), page=str(page), figures=False))
    text = page.read_text()
    assert "8.9% +- 0.9%" in text  # the T = 11 RAND share, from q_complexity.json
    tampered = text.replace("8.9% +- 0.9%", "9.9% +- 0.9%", 1)
    page.write_text(tampered)
    with pytest.raises(ConfigError, match=r"line \d+: the page has\n.*9\.9%"):
        run(ReportConfig(results_dir=str(results), page=str(page), check=True))
    # a changed data file changes the page
    data = (results / "q_complexity.json").read_text()
    (results / "q_complexity.json").write_text(data.replace('"fraction": 0.089', '"fraction": 0.5'))
    assert "50.0% +- 0.9%" in render(results)
    assert first_difference("a\nb", "a\nb") is None
    assert first_difference("a\nb\nc", "a\nb") == "the page has 2 lines, the data give 3"
    with pytest.raises(ConfigError, match="no data files"):
        run(ReportConfig(results_dir=str(tmp_path / "none")))
