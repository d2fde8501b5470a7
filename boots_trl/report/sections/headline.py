"""`fig:comparison`: BOOTS-MBSAC vs MBPO on Humanoid, and BOOTS-SAC vs SAC beside it
(``boots_ablation`` files of MBSAC or SAC on Humanoid, the Humanoid ``training_curves`` files,
the public numbers)."""

from __future__ import annotations

import json
from pathlib import Path

from boots_trl.report.data import agents_kept, of_kind
from boots_trl.report.sections.ablations import (
    ablation,
    by_seed,
    headline_agent,
    paired_side,
    plan_readings,
    reevaluate_command,
    refit_steps,
    search_of,
    summary_rows,
    trained_agents,
    verdict_side,
)
from boots_trl.report.sections.sac_settings import public_references, public_sac

HUMANOID_ALIVE_BONUS = 5.0  # Humanoid-v5's healthy_reward per step
ALIVE_BONUS = {"Humanoid": HUMANOID_ALIVE_BONUS, "Ant": 1.0}  # v5's healthy_reward per step
HUMANOID_EPISODE_STEPS = 1000
WALKS_METRES_PER_1000_STEPS = 1.0  # the stand-or-walk rule (forward reward >= 83 per metre)
WALKS_AT_LEAST_METRES = 1.0  # and farther in all than a fall carries the mass centre


def episodes_of(rows: list[dict], variant: str, k: int) -> list[dict]:
    """Every episode of ``(variant, k)`` over the rows."""
    return [e for r in rows if (r["variant"], r["k"]) == (variant, k) for e in r["episodes"]]


def made_of(
    rows: list[dict], variant: str, k: int, alive_bonus: float = HUMANOID_ALIVE_BONUS
) -> dict:
    """What a variant's returns are made of: mean length, the alive bonus alone over it
    (``alive_bonus`` per step), its share of the return, the mean forward distance, the forward
    reward per step survived (``None`` where not recorded) and how many episodes ended early."""
    episodes = episodes_of(rows, variant, k)
    steps = sum(e["length"] for e in episodes)
    length = steps / len(episodes)
    forward = None
    if all("forward" in e.get("reward_parts", {}) for e in episodes):
        forward = sum(e["reward_parts"]["forward"] for e in episodes) / steps
    mean = sum(e["return"] for e in episodes) / len(episodes)
    distance = None
    if all("x_distance" in e for e in episodes):
        distance = sum(e["x_distance"] for e in episodes) / len(episodes)
    alive = alive_bonus * length
    walks = (
        None
        if distance is None
        else distance >= max(WALKS_AT_LEAST_METRES, WALKS_METRES_PER_1000_STEPS * length / 1000)
    )
    return {"length": length, "alive": alive, "share": mean / alive, "distance": distance,
            "walks": walks, "forward_per_step": forward, "episodes": len(episodes),
            "ended_early": sum(bool(e.get("terminated")) for e in episodes)}  # fmt: skip


FASTER_BY = 1.1  # "moves faster": forward reward per step survived at least 10% above the agent's


def trades_time_for_speed(boots: dict, agent: dict) -> bool:
    """Whether BOOTS moves faster than its agent while up (forward reward per step survived,
    :data:`FASTER_BY`) and ends more episodes early (two :func:`made_of` dicts)."""
    if boots["forward_per_step"] is None or agent["forward_per_step"] is None:
        return False
    faster = boots["forward_per_step"] >= FASTER_BY * agent["forward_per_step"]
    return faster and boots["ended_early"] > agent["ended_early"]


def model_k4(summary: list[dict]) -> dict | None:
    """The summary row of BOOTS through the learned model at k = 4 (the tables' cell)."""
    return next((s for s in summary if (s["variant"], s["k"]) == ("model", 4)), None)


def point(name: str, data: dict, public: dict, env: str = "Humanoid") -> dict | None:
    """One checkpoint's row: the agent (MBSAC or SAC), BOOTS on it (k = 4, the run's model),
    their paired gain, what each return is made of, the public numbers at that step, BOOTS
    against public MBPO (by the run-level interval with >= 3 seeds, the start-state one
    otherwise; and seed by seed), whether agents are kept."""
    summary = summary_rows(data["rows"])
    policy = next((s for s in summary if s["variant"] == "policy"), None)
    boots = model_k4(summary)
    if policy is None or boots is None:
        return None
    frames = sorted({r["frames"] for r in data["rows"]})
    at = {algo: ref["returns"].get(frames[0]) for algo, ref in public.items()}
    mbpo = at.get("MBPO") if len(frames) == 1 else None
    over_seeds = "run_return_low" in boots  # >= 3 seeds: the verdict resamples them too
    run = (boots["run_return_low"], boots["run_return_high"]) if over_seeds else None
    start_state = (boots["return_low"], boots["return_high"])
    policy_made_of = made_of(data["rows"], "policy", 0, ALIVE_BONUS[env])
    boots_made_of = made_of(data["rows"], "model", 4, ALIVE_BONUS[env])
    return {
        "name": name, "agent": headline_agent(data, env), "frames": frames, "policy": policy,
        "boots": boots,
        "policy_made_of": policy_made_of, "boots_made_of": boots_made_of,
        "trades_time_for_speed": trades_time_for_speed(boots_made_of, policy_made_of),
        "public": {a: v for a, v in at.items() if v is not None and len(frames) == 1},
        "mbpo": mbpo,
        "versus_mbpo": None if mbpo is None else verdict_side(
            (start_state[0] - mbpo, start_state[1] - mbpo),
            None if run is None else (run[0] - mbpo, run[1] - mbpo)),
        "verdict_interval": {"start_state": start_state, "run_level": run,
                             "over_seeds": over_seeds},
        "seeds_above_mbpo": None if mbpo is None else sum(
            v > mbpo for v in boots["seed_returns"]),
        "kept": agents_kept(data["rows"]),
        "seeds": (trained_agents(data) or {}).get("seeds", []),
        "bundles": sorted({Path(r["agent"]).name for r in data["rows"] if r.get("agent")}),
        "search": search_of(next(r for r in data["rows"] if r["variant"] == "model")),
        "plan_k4": next((m for m in plan_readings(data) if m["k"] == 4), None),
        "oracle_k4": next((s for s in summary if (s["variant"], s["k"]) == ("oracle", 4)), None),
    }  # fmt: skip


def under_three_seeds(points: list[dict]) -> list[dict]:
    """The bundled checkpoints whose verdict rests on the start-state interval (too few seeds
    for a run-level one, :data:`boots_trl.stats.MIN_RUNS_FOR_RUN_INTERVAL`): env steps and the
    seeds evaluated."""
    return [{"frames": p["frames"], "seeds": p["seeds"]}
            for p in points if p["kept"] and not p["verdict_interval"]["over_seeds"]]  # fmt: skip


def short_episodes(data: dict) -> bool:
    """Whether a file caps its episodes below Humanoid's full length (the k = 16 sweep's
    300-step episodes): not comparable with the table's full-length returns or MBPO's."""
    return any(r.get("max_steps", HUMANOID_EPISODE_STEPS) < HUMANOID_EPISODE_STEPS
               for r in data["rows"])  # fmt: skip


def headline_points(
    results: dict[str, dict], agent: str = "MBSAC", env: str = "Humanoid"
) -> list[dict]:
    """One agent's (MBSAC or SAC) checkpoints on ``env`` in env-step order, the earlier
    replicate's first at a step; files that refit the model are not the table's (it plans with
    each run's model as trained), nor files of shorter episodes."""
    public = public_references(results)["model_based"][env]
    points = [point(n, d, public, env) for n, d in of_kind(results, "boots_ablation").items()
              if headline_agent(d, env) == agent and not refit_steps(d)
              and not short_episodes(d)]  # fmt: skip
    return sorted((p for p in points if p), key=lambda p: (p["frames"][0], p["kept"]))


def refit_points(results: dict[str, dict], agent: str, env: str = "Humanoid") -> list[dict]:
    """One agent's files that refit the model before planning: env steps, refit steps and
    BOOTS (k = 4) against the agent, paired, in env-step order."""
    out = []
    for name, data in of_kind(results, "boots_ablation").items():
        refit = refit_steps(data)
        if headline_agent(data, env) != agent or not refit:  # only the files it reads
            continue
        boots = model_k4(summary_rows(data["rows"]))
        if boots is not None:
            frames = sorted({r["frames"] for r in data["rows"]})
            out.append({"name": name, "frames": frames, "refit": refit, "boots": boots})
    return sorted(out, key=lambda p: p["frames"][0])


def seeds_from_several_runs(points: list[dict], results_dir: str) -> list[dict]:
    """The seeds whose bundled agents on a table come from more than one training run (by the
    bundles' ``run_started``; one that does not record it counts as a run of its own): per
    seed, each run's start and the env steps of its bundles."""
    by_seed: dict[int, dict[str, set[int]]] = {}
    for name in sorted({b for p in points if p["kept"] for b in p["bundles"]}):
        config = Path(results_dir) / "agents" / name / "config.json"
        if not config.is_file():  # a file naming a bundle not shipped: nothing to tell
            continue
        payload = json.loads(config.read_text())
        started = payload["bundle"].get("run_started") or "not recorded"
        runs = by_seed.setdefault(payload["config"]["seed"], {})
        runs.setdefault(started, set()).add(payload["bundle"]["frames"])
    return [{"seed": seed, "runs": [{"started": s, "frames": sorted(f)}
                                    for s, f in sorted(runs.items())]}
            for seed, runs in sorted(by_seed.items()) if len(runs) > 1]  # fmt: skip


def horizon_points(results: dict[str, dict]) -> list[dict]:
    """`fig:ablation-horizon`: per headline file that planned at k = 4 and other horizons
    (the model as trained), each other k against k = 4 from the same starts, with its side;
    by agent, env steps and episode cap."""
    from boots_trl.experiments.ablation import against_horizon

    out = []
    for name, data in of_kind(results, "boots_ablation").items():
        agent = headline_agent(data)
        if agent is None or refit_steps(data):
            continue
        against = against_horizon(data["rows"])
        at_4 = {
            (r["run"], r["frames"]) for r in data["rows"] if (r["variant"], r["k"]) == ("model", 4)
        }
        for row in against:
            row["side"] = paired_side(row)
            row["by_seed"] = by_seed(data["rows"], "model", row["k"], row["seed_differences"], at_4)
        if against:
            out.append({
                "name": name, "agent": agent, "against": against,
                "kept": agents_kept(data["rows"]),
                "frames": sorted({r["frames"] for r in data["rows"]}),
                "max_steps": max(r.get("max_steps", HUMANOID_EPISODE_STEPS) for r in data["rows"]),
            })  # fmt: skip
    return sorted(out, key=lambda p: (p["agent"], p["frames"][0], -p["max_steps"]))


def adds_to_headline_table(data: dict) -> bool:
    """Whether a headline file holds more than its table row: horizons other than k = 4,
    other dynamics, a refit model, shorter episodes, or the plan-error diagnosis."""
    rows = [r for r in data["rows"] if r["variant"] != "policy"]
    return bool(data.get("plan_errors") or refit_steps(data) or short_episodes(data)) or any(
        r["k"] != 4 or r["variant"] != "model" for r in rows
    )


def curve_reading(runs: list[dict]) -> list[dict]:
    """Per observation setting: the critic loss's first and largest window median, and the
    best evaluation return, over its seeds."""
    out = []
    for setting in sorted({r["setting"] for r in runs}, key=lambda s: s != "full observation"):
        mine = [r for r in runs if r["setting"] == setting]
        peak, peak_at = max((c["median"], c["frames"]) for r in mine for c in r["critic_loss"])
        best, best_at = max((e["policy_return"], e["frames"]) for r in mine for e in r["evals"])
        out.append({
            "setting": setting, "reached": min(r["frames"] for r in mine),
            "first": max(r["critic_loss"][0]["median"] for r in mine if r["critic_loss"]),
            "peak": peak, "peak_at": peak_at, "best": best, "best_at": best_at,
        })  # fmt: skip
    return out


def curves(name: str, data: dict) -> dict:
    """A Humanoid training-curves file: runs reached, the return per evaluation, the reading."""
    runs = sorted(data["runs"], key=lambda r: (r["setting"] != "full observation", r["seed"]))
    series = [{e["frames"]: e["policy_return"] for e in r["evals"] if "policy_return" in e}
              for r in runs]  # fmt: skip
    steps = sorted({s for one in series for s in one})
    return {
        "name": name, "runs": runs, "window": data["window"], "steps": steps,
        "table": [[one.get(s) for one in series] for s in steps],
        "reading": curve_reading(runs),
    }  # fmt: skip


def mark_retired(points: list[dict], results_dir: str) -> None:
    """Give each point the retired bundles among its own (``retired``: the agents table names
    the ``git checkout`` that restores each)."""
    from boots_trl.training.bundle import retired_bundles

    retired = retired_bundles(Path(results_dir) / "agents")
    for p in points:
        p["retired"] = [b for b in p["bundles"] if b in retired]


def context(results: dict[str, dict], where: dict) -> dict:
    """The headline table, verdict, what the returns are made of, and the runs behind them;
    BOOTS-SAC vs SAC on Humanoid at the same steps, with public SAC."""
    points = headline_points(results)
    sac_points = headline_points(results, "SAC")
    mark_retired(points + sac_points, where["results_dir"])
    references = public_references(results)
    public = references["model_based"]["Humanoid"]
    sac_steps = sorted({p["frames"][0] for p in sac_points})
    headline = {n: d for n, d in of_kind(results, "boots_ablation").items()
                if headline_agent(d) is not None}  # fmt: skip
    bundled = [p["name"] for p in points if p["kept"]]
    sac_bundled = [p["name"] for p in sac_points if p["kept"]]
    humanoid_curves = {n: d for n, d in of_kind(results, "training_curves").items()
                       if any(r["env"] == "Humanoid" for r in d["runs"])}  # fmt: skip
    return {
        "points": points,
        "several_runs": seeds_from_several_runs(points, where["results_dir"]),
        "under_three_seeds": under_three_seeds(points),
        "horizons": horizon_points(results),
        "sac_points": sac_points,
        "sac_refits": refit_points(results, "SAC"),
        "public_sac": public_sac("Humanoid", sac_steps, references),
        "public": public,
        "checked": [p for p in points if p["mbpo"] is not None],
        "reevaluate": reevaluate_command(headline[bundled[-1]], k=4) if bundled else None,
        "sac_reevaluate": (reevaluate_command(headline[sac_bundled[-1]], k=4)
                           if sac_bundled else None),
        "detailed": [ablation(n, d) for n, d in headline.items() if adds_to_headline_table(d)],
        "curves": [curves(n, d) for n, d in humanoid_curves.items()],
        "alive_bonus": HUMANOID_ALIVE_BONUS, "episode_steps": HUMANOID_EPISODE_STEPS,
        "walks_metres": WALKS_METRES_PER_1000_STEPS, "walks_at_least": WALKS_AT_LEAST_METRES,
        "figures": where["figures"],
    }  # fmt: skip


def ant_context(results: dict[str, dict], where: dict) -> dict | None:
    """`fig:comparison`'s Ant panel: BOOTS-MBSAC vs MBSAC and BOOTS-SAC vs SAC on Ant, public
    MBPO beside them, the verdict against it; ``None`` (no section) without Ant files."""
    env = "Ant"
    points = headline_points(results, "MBSAC", env)
    sac_points = headline_points(results, "SAC", env)
    if not points and not sac_points:
        return None
    mark_retired(points + sac_points, where["results_dir"])
    files = {n: d for n, d in of_kind(results, "boots_ablation").items()
             if headline_agent(d, env) is not None}  # fmt: skip
    bundled = {agent: [p["name"] for p in mine if p["kept"]]
               for agent, mine in (("MBSAC", points), ("SAC", sac_points))}  # fmt: skip
    return {
        "env": env, "points": points, "sac_points": sac_points,
        "public": public_references(results)["model_based"][env],
        "checked": [p for p in points if p["mbpo"] is not None],
        "reevaluate": {agent: reevaluate_command(files[names[-1]], k=4)
                       for agent, names in bundled.items() if names},
        "detailed": [ablation(n, d) for n, d in files.items() if adds_to_headline_table(d)],
        "alive_bonus": ALIVE_BONUS[env],
        "max_steps": max(r.get("max_steps", HUMANOID_EPISODE_STEPS)
                         for d in files.values() for r in d["rows"]),
        "hidden": sorted({group for d in files.values() for c in d.get("run_configs", {}).values()
                          for group in c.get("config", c).get("agent_ignored_groups", [])}),
    }  # fmt: skip
