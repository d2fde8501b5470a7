"""The evaluation bundles committed under docs/results/agents/: each loads, passes its checks,
and replays the deterministic-policy episode it recorded, to the return in its data file."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from boots_trl.training import load_run
from boots_trl.training.bundle import (
    MAX_BUNDLE_BYTES,
    MAX_BUNDLES_BYTES,
    bundle_bytes,
    git_output,
    is_bundle,
    retired_bundles,
)
from boots_trl.training.paired import Variant, paired_episodes

AGENTS = Path(__file__).resolve().parents[2] / "docs" / "results" / "agents"
SHIPPED = sorted(p for p in AGENTS.iterdir() if is_bundle(p)) if AGENTS.is_dir() else []


def test_the_results_ship_their_agents_within_the_size_budget():
    assert SHIPPED, f"no evaluation bundle committed under {AGENTS}"
    retired = retired_bundles(AGENTS)  # one a user restored with git does not count
    sizes = {p.name: bundle_bytes(p) for p in SHIPPED
             if p.name not in retired}  # fmt: skip
    assert max(sizes.values()) <= MAX_BUNDLE_BYTES, sizes
    assert sum(sizes.values()) <= MAX_BUNDLES_BYTES, sizes


def cited_agents() -> set[str]:
    """The bundle every data file's rows name (``agent``), by name."""
    rows = [
        r for f in AGENTS.parent.glob("*.json") for r in json.loads(f.read_text()).get("rows", [])
    ]
    return {Path(r["agent"]).name for r in rows if isinstance(r, dict) and r.get("agent")}


def test_every_cited_bundle_is_shipped_or_retired_with_the_commit_that_holds_it():
    """A row's ``agent`` is a bundle in the working tree, or one retired from it whose recorded
    commit holds it (the page's restore command works)."""
    shipped = {p.name for p in SHIPPED}
    retired = retired_bundles(AGENTS)
    assert cited_agents() <= shipped | set(retired), cited_agents() - shipped - set(retired)
    for name, entry in retired.items():  # the full history travels with any plain git clone
        listed = git_output(AGENTS, "ls-tree", "-r", "-l", entry["commit"], "--", name)
        sizes = [int(line.split()[3]) for line in listed.splitlines()]
        assert sum(sizes) == entry["size"], (name, listed)


def shortest_episode(bundle: Path) -> dict:
    """The shortest deterministic-policy episode a bundle recorded at its evaluation."""
    recorded = json.loads((bundle / "config.json").read_text())["bundle"]["evaluation"]
    return min(recorded["episodes"]["policy"], key=lambda e: e["length"])


QUICKEST = sorted(SHIPPED, key=lambda b: shortest_episode(b)["length"])[:1]


@pytest.mark.parametrize("bundle", QUICKEST, ids=lambda p: p.name)
def test_a_shipped_bundle_replays_its_recorded_episode(bundle):
    """The bundle with the shortest recorded deterministic-policy episode replays it from its
    start seed: the same length, the return to 1e-3 relative (one thread, as the trainer
    evaluated it). ``pytest -m slow`` replays every shipped bundle."""
    check_replay(bundle)


@pytest.mark.slow
@pytest.mark.parametrize("bundle", SHIPPED, ids=lambda p: p.name)
def test_every_shipped_bundle_replays_its_recorded_episode(bundle):
    check_replay(bundle)


def check_replay(bundle: Path) -> None:
    episode = shortest_episode(bundle)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        run = load_run(bundle)
        replayed = paired_episodes(
            run.eval_env, {"policy": Variant(run.agent.actor)}, [episode["start_seed"]],
            run.cfg.eval.max_steps,
        )["policy"][0]  # fmt: skip
    finally:
        torch.set_num_threads(threads)
    assert replayed.length == episode["length"]
    assert replayed.episode_return == pytest.approx(episode["return"], rel=1e-3)
