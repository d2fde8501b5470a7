"""How much search the gain needs: the planner's compute-quality frontier
(``planner_frontier``; the rule lives in :mod:`boots_trl.experiments.frontier`)."""

from __future__ import annotations

from boots_trl.report.data import of_kind


def agent_points(agent: dict) -> list[dict]:
    """An agent's searches, cheapest first, each with its model transitions per action."""
    from boots_trl.experiments.frontier import model_steps_per_action

    points = [{**p, "model_steps": model_steps_per_action(p, agent["k"])} for p in agent["points"]]
    return sorted(points, key=lambda p: (p["model_steps"], p["ms_per_action"]))


def against_paper(agents: list[dict], pick: dict) -> dict | None:
    """The pick's cost against the authors' 500 x 5 on the same agents, and the lowest share
    of its gain over the agents where 500 x 5 gains at all (its interval above 0)."""
    from boots_trl.experiments.frontier import model_steps_per_action, paper_point, setting_key

    papers = [(paper_point(a["points"]), a) for a in agents]
    if not all(paper for paper, _ in papers):
        return None
    key = tuple(pick["setting"].values())
    steps = max(model_steps_per_action(paper, a["k"]) for paper, a in papers)
    ms = max(paper["ms_per_action"] for paper, _ in papers)
    shares = [
        next(p for p in a["points"] if setting_key(p) == key)["difference"] / paper["difference"]
        for paper, a in papers
        if paper["difference_low"] > 0
    ]
    return {"steps_ratio": pick["model_steps_per_action"] / steps,
            "ms_ratio": pick["ms_per_action"] / ms,
            "lowest_share": min(shares) if shares else None, "gaining": len(shares)}  # fmt: skip


def against_pick(agents: list[dict], pick: dict) -> list[dict]:
    """Each search measured on some agents only that differs from the pick in one setting
    (kept elites or the noise scale, at the pick's candidates x iterations): per dynamics, on
    how many agents that measured both its paired gain is above the pick's, and the differences
    of the paired means (that search's minus the pick's)."""
    from boots_trl.experiments.frontier import measured_on_some, setting_key

    names = tuple(pick["setting"])
    chosen = tuple(pick["setting"].values())
    out = []
    for key in measured_on_some(agents):
        changed = [n for n, a, b in zip(names, key, chosen, strict=True) if a != b]
        if len(changed) != 1 or changed[0] in ("num_candidates", "num_iterations"):
            continue
        by_dynamics: dict[str, list[float]] = {}
        for agent in agents:
            mine = {setting_key(p): p["difference"] for p in agent["points"]}
            if key in mine and chosen in mine:
                by_dynamics.setdefault(agent["dynamics"], []).append(mine[key] - mine[chosen])
        out.append({
            "setting": dict(zip(names, key, strict=True)), "changed": changed[0],
            "dynamics": [{"dynamics": d, "better": sum(x > 0 for x in diffs), "of": len(diffs),
                          "differences": diffs} for d, diffs in sorted(by_dynamics.items())],
        })  # fmt: skip
    return out


def library_search(cem, presets: dict) -> dict:
    """The library's default search: its values and, where one gives them, its preset name."""
    values = (cem.num_candidates, cem.num_iterations, cem.num_elites)
    name = next((n for n, v in presets.items() if v == values), None)
    return {"values": values, "name": name}


def context(results: dict[str, dict], where: dict) -> dict | None:
    """Per agent its table; the search the rule picks; whether enough agents are measured."""
    from boots_trl.experiments.frontier import (
        MIN_AGENTS_FOR_DEFAULT,
        closest_search,
        measured_on_some,
    )
    from boots_trl.planners.config import SEARCH_FIELDS, SEARCH_PRESETS, CEMConfig

    files = of_kind(results, "planner_frontier")
    if not files:
        return None
    agents = sorted(next(iter(files.values()))["agents"], key=lambda a: a["label"])
    pick = closest_search(agents)  # the rule's search, or the closest to it
    default = library_search(CEMConfig(), SEARCH_PRESETS)
    dynamics = sorted({a["dynamics"] for a in agents})
    return {
        "agents": [{**a, "table": agent_points(a)} for a in agents],
        "partial": [
            dict(
                zip(
                    ("num_candidates", "num_iterations", "num_elites", "keep_elites", "init_std"),
                    key,
                    strict=True,
                )
            )
            for key in measured_on_some(agents)
        ],
        "pick": pick,
        "against_pick": against_pick(agents, pick) if pick else [],
        "paper": against_paper(agents, pick) if pick else None,
        "dynamics": dynamics,
        "min_agents": MIN_AGENTS_FOR_DEFAULT,
        "enough": len(agents) >= MIN_AGENTS_FOR_DEFAULT and set(dynamics) >= {"model", "oracle"},
        "default_search": default,
        "default_is_pick": bool(pick)
        and default["values"] == tuple(pick["setting"][k] for k in SEARCH_FIELDS),
    }
