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
