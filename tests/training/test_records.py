"""Typed experiment records (`boots_trl/training/records.py`): every row of every committed
data file reads and writes back as it was; older rows' names map in `from_dict`; unknown
fields are one line naming the valid ones."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from boots_trl.training.records import AblationRow, EpisodeRecord, RowSetup

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results"
DATA_FILES = sorted(p for p in RESULTS.glob("*.json") if "rows" in json.loads(p.read_text()))


def test_there_are_committed_ablation_data_files():
    assert len(DATA_FILES) >= 10, [p.name for p in DATA_FILES]


@pytest.mark.parametrize("path", DATA_FILES, ids=lambda p: p.name)
def test_every_committed_row_round_trips(path):
    rows = json.loads(path.read_text())["rows"]
    for row in rows:
        typed = AblationRow.from_dict(row)
        assert typed.to_dict() == row
        assert json.dumps(typed.to_dict()) == json.dumps(row)  # field order too
        assert len(typed.episodes) == typed.setup.num_episodes


def test_a_rows_fields_are_typed():
    row = AblationRow.from_dict(json.loads(DATA_FILES[0].read_text())["rows"][-1])
    assert isinstance(row.setup, RowSetup) and row.variant in ("model", "oracle")
    assert all(isinstance(e, EpisodeRecord) for e in row.episodes)
    assert row.mean_return == pytest.approx(
        sum(e.episode_return for e in row.episodes) / len(row.episodes)
    )
    assert row.cell() == (row.setup.run, row.variant, row.k)
    assert row.setup.env == row.setup.identity.split("-", 1)[0]


def test_older_rows_map_in_from_dict():
    # before rows kept their episodes: "episodes" was the count, BOOTS rows held the policy's
    old = {
        "run": "a", "identity": "Hopper-sac_boots-seed0", "frames": 100, "episodes": 3,
        "max_steps": 50, "variant": "model", "k": 2, "return": 12.5, "gain": 0.25,
        "ms_per_action": 7.0, "policy_return": 10.0,
    }  # fmt: skip
    row = AblationRow.from_dict(old)
    assert row.setup.num_episodes == 3 and row.episodes == () and row.gain == 0.25
    assert row.to_dict() == {
        "run": "a", "identity": "Hopper-sac_boots-seed0", "frames": 100, "num_episodes": 3,
        "max_steps": 50, "variant": "model", "k": 2, "episodes": [], "return": 12.5,
        "gain": 0.25, "ms_per_action": 7.0,
    }  # fmt: skip
    # episodes kept, no count: they count themselves
    episodes = [{"start_seed": 1, "return": 2.0, "length": 3}]
    row = AblationRow.from_dict({"run": "b", "variant": "policy", "k": 0,
                                 "episodes": episodes, "return": 2.0})  # fmt: skip
    assert row.setup.num_episodes == 1 and row.episodes[0].terminated is None
    assert "gain" not in row.to_dict() and row.to_dict()["episodes"] == episodes


def test_unknown_fields_are_one_line_naming_the_valid_ones():
    with pytest.raises(ValueError, match=r"an ablation row has unknown field\(s\) \['colour'\]"):
        AblationRow.from_dict({"run": "a", "variant": "policy", "k": 0, "return": 1.0,
                               "colour": "red"})  # fmt: skip
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['seed'\]; valid: .*'start_seed'"):
        EpisodeRecord.from_dict({"seed": 1, "return": 2.0, "length": 3})


def test_an_episode_writes_what_was_recorded():
    bare = EpisodeRecord(start_seed=4, episode_return=1.5, length=10)
    assert bare.to_dict() == {"start_seed": 4, "return": 1.5, "length": 10}
    full = EpisodeRecord(4, 1.5, 10, False, 2.0, 0.5, 1.25, {"forward": 2.0, "ctrl": -0.5})
    assert EpisodeRecord.from_dict(full.to_dict()) == full
    assert list(full.to_dict()) == [
        "start_seed", "return", "length", "terminated", "ms_per_action", "planned_value",
        "x_distance", "reward_parts",
    ]  # fmt: skip


def test_summarise_reads_rows_or_their_json_form_alike():
    from boots_trl.experiments.ablation import summarise

    rows = json.loads((RESULTS / "boots_sac_walker2d_50k.json").read_text())["rows"]
    assert summarise(rows) == summarise([AblationRow.from_dict(r) for r in rows])


def test_against_horizon_pairs_each_k_with_k4_from_the_same_run_and_start():
    """Brute force: each k's difference from k = 4 is the mean of its per-start differences
    (pairs by run and start seed, whatever order the episodes were stored in)."""
    from boots_trl.experiments.ablation import against_horizon

    returns = {  # run -> k -> {start seed: return}
        "a": {4: {1: 10.0, 2: 20.0, 3: 30.0}, 8: {3: 24.0, 1: 7.0, 2: 14.0},
              1: {1: 12.0, 2: 22.0, 3: 35.0}},
        "b": {4: {1: 40.0, 2: 50.0, 3: 60.0}, 8: {1: 41.0, 2: 47.0, 3: 50.0},
              1: {1: 40.0, 2: 51.0, 3: 60.0}},
    }  # fmt: skip
    rows = [{"run": run, "variant": "model", "k": k, "return": sum(by.values()) / 3,
             "episodes": [{"start_seed": s, "return": v, "length": 5} for s, v in by.items()]}
            for run, ks in returns.items() for k, by in ks.items()]  # fmt: skip
    rows.append({"run": "a", "variant": "policy", "k": 0, "return": 0.0})
    by_k = {r["k"]: r for r in against_horizon(rows)}
    assert sorted(by_k) == [1, 8]
    for k, row in by_k.items():
        diffs = [returns[run][k][s] - returns[run][4][s] for run in returns for s in (1, 2, 3)]
        assert row["difference"] == pytest.approx(sum(diffs) / len(diffs))
        assert row["difference_low"] <= row["difference"] <= row["difference_high"]
        assert row["reference_k"] == 4 and row["runs"] == 2
    assert by_k[8]["seeds_improved"] == 0 and by_k[1]["seeds_improved"] == 2
    assert against_horizon([r for r in rows if r["k"] != 4]) == []  # no k = 4: nothing
