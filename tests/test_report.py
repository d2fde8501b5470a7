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


def test_an_ablation_data_file_becomes_a_paired_table_and_a_figure(tmp_path):
    results = tmp_path / "results"
    shutil.copytree(ROOT / "docs" / "results", results)
    for committed in results.glob("boots_*.json"):  # only the file made here
        committed.unlink()

    def row(run, variant, k, returns):
        episodes = [
            {"start_seed": 10_000 + j, "return": r, "length": 300} for j, r in enumerate(returns)
        ]
        return {
            "run": run, "identity": "HalfCheetah-sac_boots-seed0", "frames": 30_000,
            "variant": variant, "k": k, "episodes": episodes, "return": sum(returns) / 3,
            "method": "cem_noise", "keep_elites": 50,
        }  # fmt: skip

    rows = [
        row("s0", "policy", 0, [100.0, 200.0, 300.0]),
        row("s1", "policy", 0, [150.0, 250.0, 350.0]),
        row("s0", "oracle", 4, [150.0, 260.0, 330.0]),
        row("s1", "oracle", 4, [200.0, 280.0, 400.0]),
    ]
    payload = {
        "config": {"max_steps": 300, "episodes": 3, "refit_steps": 0},
        "rows": rows,
        "summary": [],
        "provenance": {"command": "python recipes/boots_ablation.py ...", "commit": "abc"},
    }
    (results / "boots_test.json").write_text(__import__("json").dumps(payload))
    page = render(results)
    line = next(li for li in page.splitlines() if li.startswith("| oracle | 4 |"))
    # n = 2 runs x 3 starts; paired differences 50, 60, 30, 50, 30, 50: mean 45
    assert "| 2 x 3 |" in line and "45 [" in line
    assert "+- 0.9%" in page and "`boots_test.json`" in page
    figures = tmp_path / "figures"
    run(
        ReportConfig(
            results_dir=str(results), page=str(tmp_path / "p.md"), figures_dir=str(figures)
        )
    )
    assert (figures / "results" / "boots_test.png").stat().st_size > 1000
    # an ablation of Humanoid MBSAC runs belongs to the headline's section, not this one
    for r in rows:
        r["identity"] = "Humanoid-mbsac_boots-seed0"
    (results / "boots_test.json").write_text(__import__("json").dumps(payload))
    page = render(results)
    headline = page.index("## BOOTS-MBSAC beats MBPO on Humanoid")
    assert page.index("### Humanoid-mbsac_boots-seed0 at 30k env steps") > headline
    assert "**Not measured at today's defaults yet.**" in page[:headline]
    plan = {
        "run": "s0", "k": 4, "states": 32, "model_plan": 30.0, "model_policy": 20.0,
        "oracle_plan": 24.0, "oracle_policy": 21.0, "promised_gain": 10.0,
        "delivered_gain": 3.0, "flattery": 7.0, "plan_error": 6.0, "policy_error": -1.0,
    }  # fmt: skip
    payload["plan_errors"] = [plan]
    (results / "boots_test.json").write_text(__import__("json").dumps(payload))
    assert "| 4 | 1 x 32 | 30.0 / 24.0 | 20.0 / 21.0 | +10.0 / +3.0 | +7.0 |" in render(results)


def test_provenance_names_this_checkouts_commit_and_the_command():
    import subprocess
    import sys

    from boots_trl.provenance import provenance

    head = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    record = provenance(12.34, command=None)
    assert record["commit"].split("+")[0] == head and record["wall_seconds"] == 12.3
    assert "cores=" in record["machine"] and record["command"].startswith("python")
    argv = sys.argv
    try:
        sys.argv = ["recipes/x.py", "a=1", "hydra.searchpath=[file:///x]"]
        assert provenance(0.0)["command"] == "python recipes/x.py a=1"
    finally:
        sys.argv = argv


def _fake_run(run_dir: Path, seed: int, hidden: list[str], returns: dict, losses: dict) -> None:
    """A trainer run directory: config.json and TensorBoard events with the trainer's tags."""
    import json

    from torch.utils.tensorboard import SummaryWriter

    run_dir.mkdir(parents=True)
    config = {"env": "Humanoid", "seed": seed, "total_frames": 300_000}
    if hidden is not None:
        config["agent_ignored_groups"] = hidden
    (run_dir / "config.json").write_text(json.dumps({"recipe": "mbsac_boots", "config": config}))
    writer = SummaryWriter(str(run_dir / "tb"))
    for step, value in returns.items():
        writer.add_scalar("eval/policy_return", value, step)
        writer.add_scalar("eval/episode_length", value / 5, step)
    for step, value in losses.items():
        writer.add_scalar("loss/qvalue", value, step)
    writer.close()


def test_training_curves_become_tables_and_a_figure(tmp_path):
    """``recipes/training_curves.py``: evaluations and window medians of the critic loss (only
    complete windows) per run, labelled by the observation setting, rendered on the page."""
    from boots_trl.experiments.curves import CurvesConfig, collect, validate

    runs = tmp_path / "runs"
    _fake_run(
        runs / "full_s0", 0, None, {10_000: 100.0, 20_000: 320.0},
        {10_050: 40.0, 15_000: 50.0, 19_000: 60.0, 20_000: 1e4, 24_000: 2e4},
    )  # fmt: skip
    _fake_run(runs / "hidden_s1", 1, ["cfrc_ext"], {10_000: 300.0}, {12_000: 30.0, 21_000: 35.0})
    with pytest.raises(ConfigError, match="has no config.json"):
        validate(CurvesConfig(runs=(str(runs / "nothing"),)))
    results = tmp_path / "results"
    out = results / "humanoid_training.json"
    cfg = validate(
        CurvesConfig(runs=(str(runs / "full_s0"), str(runs / "hidden_s1")), out=str(out))
    )
    payload = collect(cfg)
    full, hidden = payload["runs"]
    assert (full["setting"], hidden["setting"]) == ("full observation", "cfrc_ext hidden")
    assert full["frames"] == 24_000 and full["evals"][1] == {
        "frames": 20_000, "policy_return": 320.0, "episode_length": 64.0,
    }  # fmt: skip
    # 10k-step windows (0, 10k], (10k, 20k]; (20k, 30k] is incomplete at 24k steps
    assert [(c["frames"], c["median"]) for c in full["critic_loss"]] == [(20_000, 55.0)]
    assert payload["provenance"]["command"]
    text = render(results)
    assert "| 10k | 100 | 300 |" in text and "| 20k | 320 |  |" in text
    assert "| 20k | 55 | 30 |" in text
    assert "full observation seed 0: 24k steps" in text
    run(ReportConfig(results_dir=str(results), page=str(tmp_path / "page.md"),
                     figures_dir=str(tmp_path / "figures")))  # fmt: skip
    assert (tmp_path / "figures" / "results" / "humanoid_training.png").stat().st_size > 10_000
