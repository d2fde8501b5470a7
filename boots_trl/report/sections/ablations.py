"""`fig:oracle-planning`: BOOTS on trained MuJoCo agents, learned model vs oracle
(``boots_ablation`` data files other than the headline's)."""

from __future__ import annotations

import re

from boots_trl.report.data import agents_kept, commands_of, of_kind

MUJOCO_ENVS = ("HalfCheetah", "Hopper", "Walker2d", "Ant", "Humanoid")


HEADLINE_RECIPES = {"mbsac_boots": "MBSAC", "sac_boots": "SAC"}  # recipe -> its agent's name
COMPARISON_ENVS = ("Humanoid", "Ant")  # `fig:comparison`'s envs, each a section of its own


def comparison_of(data: dict) -> tuple[str, str] | None:
    """``(env, agent)`` of an ablation of MBSAC or SAC runs (``"MBSAC"`` / ``"SAC"``) on one of
    `fig:comparison`'s envs (Humanoid: the headline section; Ant: its own), ``None`` for any
    other file."""
    if data["kind"] != "boots_ablation":
        return None
    pairs = {tuple(r["identity"].split("-")[:2]) for r in data["rows"]}
    if len(pairs) != 1:
        return None
    env, recipe = pairs.pop()
    if env not in COMPARISON_ENVS or recipe not in HEADLINE_RECIPES:
        return None
    return env, HEADLINE_RECIPES[recipe]


def headline_agent(data: dict, env: str = "Humanoid") -> str | None:
    """``"MBSAC"`` / ``"SAC"`` for an ablation of that agent's runs on ``env`` (Humanoid: the
    headline section's, `fig:comparison`), ``None`` for any other file."""
    found = comparison_of(data)
    return found[1] if found is not None and found[0] == env else None


def is_comparison(data: dict) -> bool:
    """An ablation of MBSAC or SAC runs on a `fig:comparison` env: a comparison section's, not
    a generic ablation subsection."""
    return comparison_of(data) is not None


def side(low: float, high: float) -> int:
    """+1 when an interval lies above 0, -1 below, 0 when it contains 0."""
    return 1 if low > 0 else -1 if high < 0 else 0


def verdict_side(start_state: tuple[float, float], run_level: tuple[float, float] | None) -> int:
    """A reading's side (the page's one rule): the start-state interval's, and where the reading
    has a run-level interval (>= 3 seeds) only if that one lies on the same side; 0 otherwise."""
    found = side(*start_state)
    return found if run_level is None or side(*run_level) == found else 0


def paired_side(row: dict, offset: float = 0.0) -> int:
    """:func:`verdict_side` of a paired row's difference (BOOTS - policy, or k - 4) minus
    ``offset``, by its start-state and (where it has one) run-level interval."""
    run = ((row["run_difference_low"] - offset, row["run_difference_high"] - offset)
           if "run_difference_low" in row else None)  # fmt: skip
    return verdict_side((row["difference_low"] - offset, row["difference_high"] - offset), run)


def seed_of(identity: str) -> str:
    """``Humanoid-mbsac_boots-seed2`` -> ``s2``: a row's seed as the tables name it."""
    found = re.search(r"seed(\d+)$", identity)
    return f"s{found.group(1)}" if found else identity


def by_seed(
    rows: list[dict],
    variant: str,
    k: int,
    differences: list[float],
    among: set[tuple] | None = None,
) -> list[dict]:
    """Each seed's paired mean difference, labelled by the seed of the ``(variant, k)`` row it
    came from, in the rows' order (the order :func:`summarise` and ``against_horizon`` pair
    in); ``among``: only rows whose ``(run, frames)`` is in it (those with a reference)."""
    labels = [seed_of(r["identity"]) for r in rows if (r["variant"], r["k"]) == (variant, k)
              and (among is None or (r["run"], r["frames"]) in among)]  # fmt: skip
    return [{"seed": seed, "difference": d} for seed, d in zip(labels, differences, strict=True)]


def summary_rows(rows: list[dict]) -> list[dict]:
    """The paired summary (recomputed from the rows), each BOOTS row with its ``side`` and
    each seed's difference."""
    from boots_trl.experiments.ablation import summarise

    summary = summarise(rows)
    for s in summary:
        s["starts"] = s["episodes"] // max(s["runs"], 1)
        if "difference" in s:
            s["side"] = paired_side(s)
            s["by_seed"] = by_seed(rows, s["variant"], s["k"], s["seed_differences"])
    return summary


def refit_steps(data: dict) -> int:
    """The most model steps an ablation fit on a run's replay before planning (0: none)."""
    return max((f.get("refit_steps", 0) for f in data.get("model_fits", [])), default=0)


def search_of(row: dict) -> dict:
    """The CEM search a row records (rows written before they recorded it were all measured
    with the authors' search, ``search="paper"``)."""
    from boots_trl.planners.config import SEARCH_PRESETS

    candidates, iterations, _ = SEARCH_PRESETS["paper"]
    return {"candidates": row.get("num_candidates", candidates),
            "iterations": row.get("num_iterations", iterations)}  # fmt: skip


MOSTLY_MODEL_ERROR = 0.5  # a plan that delivers under half the gain the model promised


def plan_verdict(promised: float, delivered: float) -> str:
    """What a plan-error row says (`plan_errors=true`): ``"model error"`` when the true dynamics
    give none of the gain the model promised, ``"mostly model error"`` when under
    :data:`MOSTLY_MODEL_ERROR` of it, ``"delivered"`` otherwise, ``"none promised"`` when the
    model promised no gain."""
    if promised <= 0:
        return "none promised"
    if delivered <= 0:
        return "model error"
    return "mostly model error" if delivered < MOSTLY_MODEL_ERROR * promised else "delivered"


def plan_readings(data: dict) -> list[dict]:
    """A file's plan errors per k (means over runs) with each k's :func:`plan_verdict`."""
    from boots_trl.experiments.ablation import plan_error_means

    return [{**m, "verdict": plan_verdict(m["promised_gain"], m["delivered_gain"])}
            for m in plan_error_means(data.get("plan_errors") or [])]  # fmt: skip


def reevaluate_command(data: dict, k: int | None = None) -> str | None:
    """The one command that re-evaluates a cell from its committed bundle (the first BOOTS
    row's, or with ``k`` the first learned-model row at that k: agent, k, dynamics, episodes,
    cap and search), or ``None`` when no row names one."""
    rows = data["rows"]
    if not agents_kept(rows):
        return None
    boots = [r for r in rows if r["variant"] != "policy"]
    at_k = [r for r in boots if (r["variant"], r["k"]) == ("model", k)]
    row = next(iter(at_k or boots or rows))
    episodes = row.get("num_episodes", data["config"].get("episodes"))
    max_steps = row.get("max_steps", data["config"].get("max_steps"))
    search = "".join(  # the search the row measured, whatever the bundle stored
        f" planner.cem.{key}={row[key]}"
        for key in ("num_candidates", "num_iterations", "num_elites", "keep_elites")
        if key in row
    )
    if "num_candidates" not in row:  # as search_of: such rows were measured with search=paper
        search = " planner.cem.search=paper" + search
    dynamics = row["variant"] if row["variant"] != "policy" else "model"
    return (
        f"python recipes/boots_ablation.py runs=[{row['agent']}] horizons=[{row['k']}] "
        f"dynamics=[{dynamics}] episodes={episodes} max_steps={max_steps}{search}"
    )


def trained_agents(data: dict) -> dict | None:
    """The trained runs behind the rows: env, seeds, training budget."""
    trained = [c.get("config", c) for c in data.get("run_configs", {}).values()]
    if not trained:
        return None
    return {"env": trained[0].get("env"), "seeds": sorted(c.get("seed") for c in trained),
            "total_frames": trained[0].get("total_frames")}  # fmt: skip


def ablation(name: str, data: dict) -> dict:
    """One ablation data file's subsection: settings, commands, paired table, figure."""
    from boots_trl.experiments.ablation import plan_table

    rows, cfg = data["rows"], data["config"]
    planner = rows[-1]
    sources = data["provenance"].get("sources") or [data["provenance"]]
    return {
        "name": name,
        "identities": sorted({r["identity"] for r in rows}),
        "frames": sorted({r["frames"] for r in rows}),
        "commands": [c for source in sources for c in commands_of(source)],
        "reevaluate": reevaluate_command(data),
        "caps": sorted({r.get("max_steps", cfg["max_steps"]) for r in rows}),
        "starts": sorted({len(r["episodes"]) for r in rows if r.get("episodes")}),
        "method": planner["method"],
        "search": search_of(planner),
        "keep_elites": planner["keep_elites"],
        "refits": sorted({f.get("refit_steps", 0) for f in data.get("model_fits", [])}) or [0],
        "from_runs": not agents_kept(rows) and refit_steps(data) > 0,  # no bundle can refit
        "agents": trained_agents(data),
        "summary": summary_rows(rows),
        "plan_errors": plan_table(data["plan_errors"]) if data.get("plan_errors") else "",
        "plan_means": plan_readings(data),
    }


def coverage(data: dict) -> dict:
    """What one file covers: agent, env, steps, seeds, episode caps, whether k is swept."""
    rows = data["rows"]
    configs = data.get("run_configs", {}).values()
    return {
        "env": next((c.get("config", c).get("env") for c in configs), None) or "?",
        "agent": "MBSAC" if any(r.get("recipe") == "mbsac_boots" for r in rows) else "SAC",
        "frames": sorted({r["frames"] for r in rows}),
        "seeds": len({r["run"] for r in rows}),
        "caps": sorted({r.get("max_steps", data["config"]["max_steps"]) for r in rows}),
        "swept": len({r["k"] for r in rows if r["variant"] == "model"}) > 1,
    }


def covered_once(files) -> list[dict]:
    """Each file's :func:`coverage`, in order, the same one once (an earlier replicate and
    the retrained runs that replace it cover the same)."""
    covered: list[dict] = []
    for c in map(coverage, files):
        if c not in covered:
            covered.append(c)
    return covered


def context(results: dict[str, dict], where: dict) -> dict:
    """Every non-headline ablation's subsection and what they leave out of the paper."""
    every = of_kind(results, "boots_ablation").values()
    files = {n: d for n, d in of_kind(results, "boots_ablation").items() if not is_comparison(d)}
    covered = covered_once(files.values())
    # an env with a comparison section of its own (Humanoid's headline, Ant's) is covered there
    envs = (
        {c["env"] for c in covered}
        | {"Humanoid"}
        | {found[0] for found in map(comparison_of, every) if found is not None}
    )
    return {
        "ablations": [ablation(n, d) for n, d in files.items()],
        "covered": covered,
        "swept": any(c["swept"] for c in covered),
        "has_mbsac": any(c["agent"] == "MBSAC" for c in covered),
        "missing_envs": [e for e in MUJOCO_ENVS if e not in envs],
    }
