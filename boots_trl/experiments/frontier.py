"""The planner's compute-quality frontier: BOOTS's paired gain against its milliseconds per
action over a grid of CEM searches (candidates x iterations x kept elites x noise scale).

Each grid point is one paired ablation (:mod:`boots_trl.experiments.ablation`) in its own
folder under ``out_dir``, so an interrupted frontier resumes cell by cell; the agent's points
are merged into one data file (``kind: planner_frontier``), which ``recipes/report.py`` turns
into the results page's frontier section and figure, and :func:`cheapest_within_best` reads
to pick a default search.

    python recipes/planner_frontier.py runs=[docs/results/agents/humanoid-mbsac-s0-100k] \\
        dynamics=model horizon=4 data_file=docs/results/planner_frontier.json
"""

from __future__ import annotations

import json
from pathlib import Path

from boots_trl.compat import SchemaError, load_data_file, stamp
from boots_trl.config import ConfigError, config_to_dict
from boots_trl.experiments.frontier_config import (
    FRONTIER_KIND,
    FrontierConfig,
    grid,
    setting_name,
    validate,
)
from boots_trl.provenance import provenance
from boots_trl.training.records import AblationRow


def ablation_configs(cfg: FrontierConfig) -> list:
    """One paired ablation per grid point (same runs, starts, dynamics and k)."""
    from boots_trl.experiments.ablation_config import AblationConfig

    return [
        AblationConfig(
            runs=cfg.runs, horizons=(cfg.horizon,), dynamics=(cfg.dynamics,),
            episodes=cfg.episodes, max_steps=cfg.max_steps, seed=cfg.seed, threads=cfg.threads,
            planner=overrides, out_dir=str(Path(cfg.out_dir) / setting_name(overrides)),
            resume=True,
        )
        for overrides in grid(cfg)
    ]  # fmt: skip


def settings_of(overrides: tuple[str, ...]) -> dict[str, float | int]:
    """``{"num_candidates": 500, ...}`` from a grid point's ``cem.*`` overrides."""
    out = {}
    for item in overrides:
        key, value = item.removeprefix("cem.").split("=", 1)
        out[key] = float(value) if key == "init_std" else int(value)
    return out


def model_steps_per_action(setting: dict, k: int) -> int:
    """Model transitions one planned action costs: ``k`` steps for each candidate rolled out,
    ``n`` in the first iteration and ``n - kept`` in each later one (kept elites are not
    rolled out again). The load-independent cost of a search; ms per action is the clock's."""
    n, kept = setting["num_candidates"], setting["keep_elites"]
    return k * (n + (setting["num_iterations"] - 1) * (n - kept))


def frontier_point(
    overrides: tuple[str, ...], rows: list[AblationRow], cfg: FrontierConfig
) -> dict:
    """One grid point's reading: the search, its ms per action and the paired gain."""
    from boots_trl.experiments.ablation import summarise
    from boots_trl.training.paired import ms_per_action

    summary = summarise(rows)
    cell = next(s for s in summary if (s["variant"], s["k"]) == (cfg.dynamics, cfg.horizon))
    policy = next(s for s in summary if s["variant"] == "policy")
    planned = [e for r in rows if r.variant == cfg.dynamics for e in r.episodes]
    keep = ("return_mean", "difference", "difference_low", "difference_high", "gain")
    keep += ("gain_low", "gain_high", "p_improvement", "seeds_improved", "seeds", "runs")
    settings = settings_of(overrides)
    return {
        **settings,
        "model_steps_per_action": model_steps_per_action(settings, cfg.horizon),
        "ms_per_action": ms_per_action(planned),
        "policy_return": policy["return_mean"],
        **{key: cell.get(key) for key in keep},
    }


def agent_label(cfg: FrontierConfig, rows: list[AblationRow]) -> str:
    """``Humanoid MBSAC 100k, model k = 4``: what the agent is, from its rows."""
    from boots_trl.experiments.ablation import ALGORITHM_NAMES

    if cfg.label:
        return cfg.label
    first = rows[0].setup
    env = first.env
    frames = sorted({r.setup.frames for r in rows})
    steps = "/".join(f"{f // 1000}k" if f % 1000 == 0 else str(f) for f in frames)
    algorithm = ALGORITHM_NAMES.get(first.recipe, first.recipe)
    return f"{env} {algorithm} {steps}, {cfg.dynamics} k = {cfg.horizon}"


def merge_agent(path: Path, entry: dict, cfg: FrontierConfig, seconds: float) -> dict:
    """Add (or, for the same label with no changed point, replace) the agent in the data
    file at ``path``; a point measured differently before is refused, never overwritten."""
    payload = stamp({"agents": []}, FRONTIER_KIND)
    if path.is_file():
        try:
            payload = load_data_file(path)
        except SchemaError as error:
            raise ConfigError(f"data_file={error}: kept") from None
        if payload.get("kind") != FRONTIER_KIND:
            raise ConfigError(f"data_file={path} holds kind {payload.get('kind')!r}: kept")
    agents = payload["agents"]
    old = next((a for a in agents if a["label"] == entry["label"]), None)
    if old is not None:
        before = {setting_key(p): p for p in old["points"]}
        changed = [k for k, p in ((setting_key(p), p) for p in entry["points"])
                   if k in before and before[k] != p]  # fmt: skip
        if changed:
            raise ConfigError(
                f"data_file={path} holds {entry['label']!r} with other numbers at {changed[:2]}:"
                " kept; give another label= or data_file="
            )
        kept = [p for k, p in before.items() if k not in {setting_key(p) for p in entry["points"]}]
        entry = {**entry, "points": sorted(kept + entry["points"], key=setting_key)}
        agents.remove(old)
    record = provenance(seconds)
    if old is not None and kept:  # the earlier runs behind the points kept
        earlier = old.get("provenance", {})
        record["resumed_from"] = [*earlier.pop("resumed_from", []), earlier]
    agents.append({**entry, "provenance": record, "config": config_to_dict(cfg)})
    from boots_trl.training.run_dir import write_atomic

    write_atomic(path, json.dumps(payload, indent=1) + "\n")
    return payload


def measured_on_some(agents: list[dict]) -> list[tuple]:
    """The searches measured on some agents but not on all (not compared by the rule)."""
    keys = [{setting_key(p) for p in a["points"]} for a in agents]
    return sorted(set.union(*keys) - set.intersection(*keys)) if keys else []


def setting_key(point: dict) -> tuple:
    """A point's search: (candidates, iterations, elites, kept elites, init_std)."""
    keys = ("num_candidates", "num_iterations", "num_elites", "keep_elites", "init_std")
    return tuple(point[k] for k in keys)


def run(cfg: FrontierConfig) -> dict:
    """Validate every grid point, evaluate them (cheapest first), merge the agent's entry."""
    import time

    from boots_trl.experiments.ablation import run as run_ablation
    from boots_trl.experiments.ablation_config import validate as validate_ablation

    cfg = validate(cfg)
    configs = [validate_ablation(a) for a in ablation_configs(cfg)]  # all before any work
    start = time.perf_counter()
    points, rows = [], []
    for overrides, ablation in zip(grid(cfg), configs, strict=True):
        result = run_ablation(ablation)
        rows = [AblationRow.from_dict(row) for row in result["rows"]]
        points.append(frontier_point(overrides, rows, cfg))
    entry = {
        "label": agent_label(cfg, rows),
        "runs": list(cfg.runs),
        "agents": sorted({r.setup.agent or r.setup.run for r in rows}),
        "dynamics": cfg.dynamics,
        "k": cfg.horizon,
        "episodes": cfg.episodes,
        "max_steps": cfg.max_steps,
        "points": sorted(points, key=setting_key),
    }
    path = Path(cfg.data_file or Path(cfg.out_dir) / f"{FRONTIER_KIND}.json")
    merge_agent(path, entry, cfg, time.perf_counter() - start)
    return {"entry": entry, "data_file": str(path), "seconds": time.perf_counter() - start}


def paper_point(points: list[dict]) -> dict | None:
    """The authors' search (500 candidates x 5 iterations, kept elites on) among ``points``."""
    found = [p for p in points if (p["num_candidates"], p["num_iterations"]) == (500, 5)]
    return max(found, key=lambda p: p["keep_elites"], default=None)


def closest_search(agents: list[dict]) -> dict | None:
    """The search the data support best: among the searches measured on *every* agent, the
    one whose paired gain (BOOTS - policy) lies inside the start-state interval of that
    agent's best search (over all it measured) on the most agents; ties go to the cheapest
    (fewest model transitions per action, then its slowest ms per action over the agents).

    The paired difference, not the relative gain: a ratio's interval also carries the policy
    mean's noise, so over a weak policy it is wide enough to admit almost any search. Also
    returns ``within`` (how many agents) and ``short`` (the labels of the agents where it
    falls outside); ``None`` when no search is measured on every agent."""
    common = set.intersection(*({setting_key(p) for p in a["points"]} for a in agents))
    ranked = []
    for key in common:
        short, slowest, steps = [], 0.0, 0
        for agent in agents:
            best = max(agent["points"], key=lambda p: p["difference"])
            point = next(p for p in agent["points"] if setting_key(p) == key)
            if point["difference"] < best["difference_low"]:
                short.append(agent.get("label", "?"))
            slowest = max(slowest, point["ms_per_action"])
            steps = max(steps, model_steps_per_action(point, agent["k"]))
        ranked.append((len(short), steps, slowest, key, short))
    if not ranked:
        return None
    _, steps, slowest, key, short = min(ranked)
    return {"setting": dict(zip(("num_candidates", "num_iterations", "num_elites",
                                 "keep_elites", "init_std"), key, strict=True)),
            "model_steps_per_action": steps, "ms_per_action": slowest,
            "within": len(agents) - len(short), "short": short}  # fmt: skip


def cheapest_within_best(agents: list[dict]) -> dict | None:
    """The default rule: the cheapest search measured on every agent whose paired gain lies
    inside the interval of each agent's best search, on *every* agent (:func:`closest_search`
    when it falls short nowhere); ``None`` when no search qualifies."""
    closest = closest_search(agents)
    return closest if closest is not None and not closest["short"] else None


MIN_AGENTS_FOR_DEFAULT = 3  # agents (both dynamics among them) before a default may move
