"""The planner frontier: its grid, its default rule, a run on a smoke bundle, its data file."""

from __future__ import annotations

import json

import pytest

from boots_trl.compat import SCHEMA_VERSION
from boots_trl.config import ConfigError
from boots_trl.experiments.frontier import (
    cheapest_within_best,
    merge_agent,
    run,
    setting_key,
)
from boots_trl.experiments.frontier_config import FrontierConfig, grid, setting_name, validate


def test_the_grid_lists_each_search_once_cheapest_first_with_ten_percent_elites():
    cfg = FrontierConfig(
        runs=("x",), candidates=(500, 32), iterations=(5, 1), keep_elites=(True, False)
    )
    names = [setting_name(o) for o in grid(cfg)]
    # one iteration keeps nothing: listed once; elites = round(0.1 n) (at least 1)
    assert names == [
        "n32_i1_e3_k0_s1.0",
        "n32_i5_e3_k3_s1.0",
        "n32_i5_e3_k0_s1.0",
        "n500_i1_e50_k0_s1.0",
        "n500_i5_e50_k50_s1.0",
        "n500_i5_e50_k0_s1.0",
    ]


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"runs": ()}, "runs must name at least one"),
        ({"runs": ("/nonexistent",)}, "runs without config.json"),
        ({"dynamics": "dream"}, "dynamics must be one of"),
        ({"candidates": (1, 8)}, "candidates must be >= 2"),
        ({"init_std": (0.0,)}, "init_std must be > 0"),
        ({"elite_fraction": 0.0}, "elite_fraction must be in"),
        ({"data_file": "out.txt"}, "must be a .json file path"),
    ],
)
def test_bad_frontier_settings_are_one_line(tmp_path, overrides, message):
    (tmp_path / "config.json").write_text("{}")
    cfg = FrontierConfig(**{"runs": (str(tmp_path),), **overrides})
    with pytest.raises(ConfigError, match=message):
        validate(cfg)


def _point(n, i, ms, gain, low, high, keep=0):
    """A search whose paired difference (BOOTS - policy) is ``gain`` [low, high]."""
    return {
        "num_candidates": n, "num_iterations": i, "num_elites": max(1, n // 10),
        "keep_elites": keep, "init_std": 1.0, "ms_per_action": ms, "difference": gain,
        "difference_low": low, "difference_high": high,
    }  # fmt: skip


def test_the_default_is_the_cheapest_search_inside_the_best_interval_on_every_agent():
    a = {"k": 1, "points": [
        _point(500, 5, 100, 0.50, 0.40, 0.60), _point(64, 2, 10, 0.45, 0.3, 0.6),
        _point(32, 1, 3, 0.10, 0.0, 0.2),
    ]}  # fmt: skip
    b = {"k": 1, "points": [
        _point(500, 5, 300, 0.20, 0.10, 0.30), _point(64, 2, 30, 0.12, 0.0, 0.25),
        _point(32, 1, 9, 0.15, 0.05, 0.25),
    ]}  # fmt: skip
    pick = cheapest_within_best([a, b])
    assert (pick["setting"]["num_candidates"], pick["ms_per_action"]) == (64, 30)
    assert pick["model_steps_per_action"] == 64 + (64 - 0)  # k = 1, 2 iterations, none kept
    b["points"][1]["difference"] = 0.05  # now below b's best interval [0.10, 0.30]
    assert cheapest_within_best([a, b])["setting"]["num_candidates"] == 500
    c = {"k": 1, "points": [_point(500, 5, 100, 0.5, 0.4, 0.6), _point(8, 1, 1, 0.1, 0, 0.2)]}
    d = {"k": 1, "points": [_point(500, 5, 100, 0.5, 0.4, 0.6)]}  # 8 x 1 not measured here
    assert cheapest_within_best([c, d])["setting"]["num_candidates"] == 500
    assert cheapest_within_best([c])["setting"]["num_candidates"] == 500  # 0.1 < 0.4


def test_model_steps_count_the_rollouts_a_search_makes():
    from boots_trl.experiments.frontier import model_steps_per_action

    paper = {"num_candidates": 500, "num_iterations": 5, "keep_elites": 50}
    assert model_steps_per_action(paper, 4) == 4 * (500 + 4 * 450)
    assert model_steps_per_action({**paper, "keep_elites": 0}, 4) == 4 * 2500


@pytest.fixture(scope="module")
def smoke_bundle(tmp_path_factory):
    from boots_trl.training import load_run
    from boots_trl.training.bundle import write_bundle
    from tests.training.helpers import _train

    run_dir = tmp_path_factory.mktemp("frontier") / "run"
    _train(run_dir)
    run_ = load_run(run_dir)
    return write_bundle(run_, run_dir.parent / "halfcheetah-sac-s0-200", run_.recipe)


def test_a_frontier_on_a_bundle_writes_one_point_per_search_and_renders(smoke_bundle, tmp_path):
    data_file = tmp_path / "planner_frontier.json"
    cfg = FrontierConfig(
        runs=(str(smoke_bundle),), horizon=1, candidates=(4, 8), iterations=(1, 2),
        keep_elites=(True,), episodes=1, max_steps=10, out_dir=str(tmp_path / "out"),
        data_file=str(data_file),
    )  # fmt: skip
    result = run(cfg)
    payload = json.loads(data_file.read_text())
    assert payload["kind"] == "planner_frontier" and payload["schema_version"] == SCHEMA_VERSION
    (agent,) = payload["agents"]
    assert agent["label"] == "HalfCheetah SAC 200, model k = 1"
    assert [setting_key(p)[:2] for p in agent["points"]] == [(4, 1), (4, 2), (8, 1), (8, 2)]
    assert all(p["ms_per_action"] > 0 for p in agent["points"])
    assert result["entry"]["points"] == agent["points"]
    # run again: every cell resumes, the numbers are the same, the entry is replaced
    run(cfg)
    again = json.loads(data_file.read_text())["agents"]
    assert len(again) == 1 and again[0]["points"] == agent["points"]
    # different numbers under the same label are refused, the file kept
    changed = {**agent, "points": [{**agent["points"][0], "gain": 9.0}]}
    with pytest.raises(ConfigError, match="with other numbers"):
        merge_agent(data_file, changed, cfg, 1.0)
    assert json.loads(data_file.read_text())["agents"][0]["points"] == agent["points"]
    from boots_trl.report.figures import plot_frontier
    from boots_trl.report.sections import frontier
    from boots_trl.report.templating import render_template

    context = frontier.context({"planner_frontier": payload}, {})
    text = render_template("frontier.md.j2", context)
    assert "### HalfCheetah SAC 200, model k = 1" in text and "| 4 x 1 |" in text
    flat = " ".join(text.split())  # the paragraph wraps wherever its numbers put the breaks
    assert "**The search this supports.**" in flat and "stays the authors' 500 x 5" in flat
    plot_frontier(payload, tmp_path / "frontier.png")
    assert (tmp_path / "frontier.png").stat().st_size > 0


def test_the_library_default_search_is_the_one_the_committed_frontier_supports():
    """The default moves only with the data: CEMConfig()'s candidates x iterations x elites are
    the committed frontier's search by its rule (or, where no search meets it on every agent,
    the closest), measured on enough agents with both dynamics."""
    from pathlib import Path

    from boots_trl.compat import load_data_file
    from boots_trl.experiments.frontier import MIN_AGENTS_FOR_DEFAULT
    from boots_trl.planners.config import SEARCH_PRESETS, CEMConfig

    root = Path(__file__).resolve().parents[2]
    agents = load_data_file(root / "docs" / "results" / "planner_frontier.json")["agents"]
    assert len(agents) >= MIN_AGENTS_FOR_DEFAULT
    assert {a["dynamics"] for a in agents} >= {"model", "oracle"}
    from boots_trl.experiments.frontier import closest_search, measured_on_some

    closest = closest_search(agents)
    # where it falls short of the rule, the agent's best is a search tried on some agents only
    # (another axis, not yet measured everywhere), never one the default was compared with
    partial = set(measured_on_some(agents))
    for agent in agents:
        if agent["label"] in closest["short"]:
            best = max(agent["points"], key=lambda p: p["difference"])
            assert setting_key(best) in partial, agent["label"]
    pick = closest["setting"]
    cem = CEMConfig()
    assert (cem.num_candidates, cem.num_iterations, cem.num_elites) == (
        pick["num_candidates"], pick["num_iterations"], pick["num_elites"],
    )  # fmt: skip
    assert cem.kept_elites == pick["keep_elites"] and cem.init_std == pick["init_std"]
    assert SEARCH_PRESETS["fast"] == (cem.num_candidates, cem.num_iterations, cem.num_elites)


def test_new_searches_join_an_agent_with_the_earlier_points_and_their_provenance(tmp_path):
    """Another grid on the same agent (label) adds its points and keeps the earlier ones, and
    the earlier run's provenance stays in the record (``resumed_from``)."""
    path = tmp_path / "frontier.json"
    cfg = FrontierConfig(runs=("x",))
    first = {"label": "A", "k": 1, "dynamics": "model", "points": [_point(32, 1, 3, 0.1, 0, 0.2)]}
    merge_agent(path, first, cfg, 1.0)
    second = {**first, "points": [_point(32, 1, 3, 0.1, 0, 0.2, keep=0) | {"init_std": 0.5}]}
    (agent,) = merge_agent(path, second, cfg, 2.0)["agents"]
    assert sorted(p["init_std"] for p in agent["points"]) == [0.5, 1.0]
    assert [p["wall_seconds"] for p in agent["provenance"]["resumed_from"]] == [1.0]
    assert agent["provenance"]["wall_seconds"] == 2.0


def test_the_closest_search_names_the_agents_where_it_falls_short():
    from boots_trl.experiments.frontier import closest_search

    a = {"label": "a", "k": 1, "points": [_point(500, 5, 100, 0.5, 0.4, 0.6),
                                          _point(64, 2, 10, 0.45, 0.3, 0.6)]}  # fmt: skip
    b = {"label": "b", "k": 1, "points": [_point(500, 5, 100, 0.5, 0.4, 0.6),
                                          _point(64, 2, 10, 0.1, 0.0, 0.2)]}  # fmt: skip
    closest = closest_search([a, b])  # 64 x 2 short on b: 500 x 5 meets the rule on both
    assert closest["setting"]["num_candidates"] == 500 and closest["short"] == []
    extra = {**b, "points": [*b["points"], _point(8, 1, 1, 0.9, 0.8, 1.0, keep=0)]}
    closest = closest_search([a, extra])  # 8 x 1, only on b, is b's best: both fall short
    assert closest["short"] == ["b"] and closest["within"] == 1
    assert cheapest_within_best([a, extra]) is None


def test_a_search_one_setting_away_from_the_pick_is_compared_with_it_per_dynamics():
    """Noise std 2 at the pick's size, on some agents only: counted above / below the pick per
    dynamics; searches of another size, or two settings away, are left out."""
    from boots_trl.experiments.frontier import closest_search
    from boots_trl.report.sections.frontier import against_pick

    def agent(label, dynamics, pick_gain, wide_gain, extra=()):
        wide = {**_point(128, 5, 20, wide_gain, wide_gain - 1, wide_gain + 1), "init_std": 2.0}
        points = [_point(128, 5, 20, pick_gain, pick_gain - 1, pick_gain + 1), wide, *extra]
        return {"label": label, "k": 1, "dynamics": dynamics, "points": points}

    other = {**_point(32, 1, 1, 0.0, -1, 1), "init_std": 2.0}  # another size: not compared
    agents = [agent("o1", "oracle", 10, 15), agent("o2", "oracle", 10, 8),
              agent("m1", "model", 5, 1), agent("m2", "model", 5, 2, extra=[other]),
              {"label": "m3", "k": 1, "dynamics": "model",
               "points": [_point(128, 5, 20, 5, 4, 6)]}]  # fmt: skip
    pick = closest_search(agents)
    assert (pick["setting"]["num_candidates"], pick["setting"]["init_std"]) == (128, 1.0)
    (wide,) = against_pick(agents, pick)
    assert (wide["changed"], wide["setting"]["init_std"]) == ("init_std", 2.0)
    assert wide["dynamics"] == [
        {"dynamics": "model", "better": 0, "of": 2, "differences": [-4, -3]},
        {"dynamics": "oracle", "better": 1, "of": 2, "differences": [5, -2]},
    ]
