"""Training curves (`boots_trl/experiments/curves.py`, `recipes/training_curves.py`):
saved runs' evaluations and critic loss become a data file, tables and a figure."""

from __future__ import annotations

from pathlib import Path

import pytest

from boots_trl.config import ConfigError
from boots_trl.report import ReportConfig, render, run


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
    # the second run's (10k, 20k] window: its one point at 12k (21k is past its last step)
    assert [(c["frames"], c["median"]) for c in hidden["critic_loss"]] == [(20_000, 30.0)]
    assert "full observation seed 0: 24k steps" in " ".join(text.split())
    run(ReportConfig(results_dir=str(results), page=str(tmp_path / "page.md"),
                     figures_dir=str(tmp_path / "figures")))  # fmt: skip
    assert (tmp_path / "figures" / "results" / "humanoid_training.png").stat().st_size > 10_000


def test_evaluation_episodes_are_read_from_the_runs_evaluations_file(tmp_path):
    """Each evaluation of the data file carries its episodes' returns from the run's
    ``evaluations.json`` (what the trainer writes), per kind; evaluations without a stored
    entry keep only their TensorBoard means."""
    import json

    from boots_trl.experiments.curves import episode_returns, read_run

    run_dir = tmp_path / "run"
    _fake_run(run_dir, 0, None, {10_000: 2.0, 20_000: 5.0}, {})
    assert episode_returns(str(run_dir)) == {}
    stored = {"evaluations": [{"frames": 20_000, "episodes": {
        "policy": [{"return": 4.0, "length": 10}, {"return": 6.0, "length": 12}],
        "stochastic": [{"return": 1.0, "length": 3}],
    }}]}  # fmt: skip
    (run_dir / "evaluations.json").write_text(json.dumps(stored))
    evals = read_run(str(run_dir), 10_000)["evals"]
    assert "policy_episodes" not in evals[0]
    assert evals[1]["policy_episodes"] == [4.0, 6.0]
    assert evals[1]["stochastic_episodes"] == [1.0]
