"""SAC's own settings against public (CleanRL) SAC: ``training_curves`` files of SAC runs on
one env, a subsection per env."""

from __future__ import annotations

from boots_trl.report.data import of_kind


def is_sac_settings(data: dict) -> bool:
    """A training_curves file of SAC runs on one env."""
    runs = data.get("runs", [])
    return (
        bool(runs)
        and all(r["recipe"] == "sac_boots" for r in runs)
        and len({r["env"] for r in runs}) == 1
    )


def sac_variant(run: dict) -> tuple[int, str]:
    """``(how many settings differ from ours, label)`` of a run, from its stored config: the
    critics' and alpha's own learning rates and the delayed actor (absent keys: ``sac.lr``,
    every update)."""
    sac = run["config"]["sac"]
    parts = []
    if sac.get("qvalue_lr") or sac.get("alpha_lr"):
        rates = [sac.get("qvalue_lr") or sac["lr"], sac.get("alpha_lr") or sac["lr"]]
        parts.append("critic / alpha lr " + " / ".join(f"{r:g}" for r in rates))
    every = sac.get("actor_update_every", 1)
    if every != 1:
        parts.append(f"{every} actor steps every {every} updates")
    if not parts:
        return 0, f"ours: lr {sac['lr']:g} for all, actor every update"
    return len(parts), " + ".join(parts)


def variant_overrides(run: dict) -> str:
    """The command-line overrides that give a run's SAC settings (empty: ours)."""
    sac = run["config"]["sac"]
    every = sac.get("actor_update_every", 1)
    parts = [f"sac.{key}={sac[key]:g}" for key in ("qvalue_lr", "alpha_lr") if sac.get(key)]
    if every != 1:
        parts.append(f"sac.actor_update_every={every}")
    return " ".join(parts)


def settings_variants(runs: list[dict]) -> dict[str, list[dict]]:
    """``{variant label: its runs, by seed}``, ours first, then by how many settings differ."""
    variants: dict[tuple[int, str], list[dict]] = {}
    for r in sorted(runs, key=lambda r: r["seed"]):
        variants.setdefault(sac_variant(r), []).append(r)
    return {label: mine for (_, label), mine in sorted(variants.items())}


def at_step(run: dict, step: int, value: str) -> float | None:
    """The run's ``value`` at the evaluation of env step ``step`` (None if not reached)."""
    return next((e[value] for e in run["evals"] if e["frames"] == step and value in e), None)


def last_common_step(runs: list[dict]) -> int:
    """The last evaluation step every run reached."""
    return min(max(e["frames"] for e in r["evals"]) for r in runs)


def settings_table(runs: list[dict], value: str) -> dict:
    """One row per setting: ``value`` at each evaluation, mean over seeds and each seed's,
    the mean wall time and env steps per second of a run."""
    steps = sorted({e["frames"] for r in runs for e in r["evals"] if value in e})
    rows = []
    for variant, mine in settings_variants(runs).items():
        cells = []
        for step in steps:
            values = [v for r in mine if (v := at_step(r, step, value)) is not None]
            cells.append({"mean": sum(values) / len(values), "seeds": values} if values else None)
        timed = [r for r in mine if r.get("wall_seconds")]
        rows.append({
            "variant": variant, "seeds": [r["seed"] for r in mine], "cells": cells,
            "wall": sum(r["wall_seconds"] for r in timed) / len(timed) if timed else None,
            "rate": sum(r["frames"] / r["wall_seconds"] for r in timed) / len(timed)
            if timed else None,
        })  # fmt: skip
    return {"steps": steps, "rows": rows}


def settings_differences(runs: list[dict], value: str) -> dict:
    """Each setting minus ours at the last common evaluation, paired by seed."""
    variants = list(settings_variants(runs).items())
    ours = {r["seed"]: r for r in variants[0][1]}
    last = last_common_step(runs)
    out = []
    for variant, mine in variants[1:]:
        pairs = []
        for r in mine:
            mine_at, ours_at = at_step(r, last, value), None
            if r["seed"] in ours:
                ours_at = at_step(ours[r["seed"]], last, value)
            if mine_at is not None and ours_at is not None:
                pairs.append({"seed": r["seed"], "difference": mine_at - ours_at})
        if pairs:
            mean = sum(p["difference"] for p in pairs) / len(pairs)
            out.append({"variant": variant, "mean": mean, "pairs": pairs})
    return {"step": last, "variants": out}


def final_estimates(runs: list[dict], value: str = "policy") -> dict | None:
    """Per setting at the last common evaluation: the mean over seeds x episodes with its
    stratified-bootstrap 95% CI (episodes resampled inside each seed); ``None`` when the file
    stored no episode returns."""
    from boots_trl.stats import mean_estimate

    last = last_common_step(runs)
    key = f"{value}_episodes"
    out = []
    for variant, mine in settings_variants(runs).items():
        strata = [e[key] for r in mine for e in r["evals"] if e["frames"] == last and key in e]
        if len(strata) != len(mine):
            return None
        est = mean_estimate(strata)
        out.append({"variant": variant, "value": est.value, "low": est.low, "high": est.high,
                    "seeds": len(strata), "episodes": len(strata[0])})  # fmt: skip
    return {"step": last, "variants": out}


MODEL_BASED_ENVS = {"humanoid": "Humanoid", "ant": "Ant"}  # <algo>_<env> entries' env names


def public_references(results: dict[str, dict]) -> dict:
    """The public numbers the page compares with (the ``public_references`` file):
    ``{"sac": {env: [{source, what, returns: {env steps: return}}]}, "model_based": {env:
    {algorithm: {source, returns}}}}`` (MBPO and DHMBPO on Humanoid, MBPO on Ant, from its
    ``<algo>_<env>`` entries); empty where the file is absent."""
    data = next(iter(of_kind(results, "public_references").values()), {})

    def by_step(entry: dict) -> dict:
        return {**entry, "returns": {int(k): v for k, v in entry["returns"].items()}}

    sac = {env: [by_step(e) for e in entries] for env, entries in data.get("sac", {}).items()}
    model_based: dict[str, dict] = {env: {} for env in MODEL_BASED_ENVS.values()}
    for name, entry in data.items():
        algo, _, env = name.rpartition("_")
        if algo and env in MODEL_BASED_ENVS:
            model_based[MODEL_BASED_ENVS[env]][algo.upper()] = by_step(entry)
    return {"sac": sac, "model_based": model_based}


def public_sac(env: str, steps: list[int], references: dict) -> list[dict]:
    """Public SAC returns at the runs' evaluation steps, with their sources."""
    out = []
    for entry in references["sac"].get(env, []):
        at = [(s, entry["returns"][s]) for s in steps if s in entry["returns"]]
        if at:
            out.append({"source": entry["source"], "what": entry["what"], "at": at})
    return out


def subsection(name: str, data: dict, references: dict) -> dict:
    """One env's runs: command, tables, paired differences, final estimates, public SAC."""
    runs = data["runs"]
    variants = [variant_overrides(mine[0]) for mine in settings_variants(runs).values()]
    return {
        "name": name, "env": runs[0]["env"], "total": max(r["total_frames"] for r in runs),
        "evaluation": runs[0]["config"]["eval"], "variants": variants,
        "machine": data.get("provenance", {}).get("machine", "?"),
        "deterministic": settings_table(runs, "policy_return"),
        "stochastic": settings_table(runs, "stochastic_return"),
        "deterministic_differences": settings_differences(runs, "policy_return"),
        "stochastic_differences": settings_differences(runs, "stochastic_return"),
        "final": final_estimates(runs),
        "public": public_sac(runs[0]["env"],
                             sorted({e["frames"] for r in runs for e in r["evals"]}), references),
    }  # fmt: skip


def context(results: dict[str, dict], where: dict) -> dict:
    """A subsection per env, HalfCheetah first."""
    files = {n: d for n, d in of_kind(results, "training_curves").items() if is_sac_settings(d)}
    order = sorted(files, key=lambda n: (files[n]["runs"][0]["env"] != "HalfCheetah", n))
    references = public_references(results)
    return {"subsections": [subsection(n, files[n], references) for n in order],
            "figures": where["figures"]}  # fmt: skip
