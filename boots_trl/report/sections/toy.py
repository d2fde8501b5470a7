"""`fig:random-MDP`: DQN, BOOTS-DQN and the model-based baselines against the optimum
(``toy_boots`` data files: the default budget and, where run, the long one)."""

from __future__ import annotations

import math

SMALL_GAP = 0.01  # normalised return: "the same" below this (the diagnosis rows' rule)


def seed_std(row: dict) -> float:
    """The sample std over seeds (ddof 1; files that stored ddof 0 converted)."""
    n = len(row["seeds"])
    return row["std"] if row.get("std_ddof") == 1 else row["std"] * math.sqrt(n / (n - 1))


def table_rows(data: dict) -> list[dict]:
    """The table: method, setting, mean and sample std of return / optimum, seeds."""
    return [
        {"method": r["method"], "setting": r["setting"], "mean": r["final_normalized_return"],
         "std": seed_std(r), "seeds": len(r["seeds"])}
        for r in data["table"]
    ]  # fmt: skip


def diagnosis(rows: list[dict]) -> dict | None:
    """What separates model and Q: the largest |true model - learned model| over k with the
    learned Q, and the lowest return of the learned model with the exact Q*."""
    boots = {r["setting"]: r["mean"] for r in rows if r["method"] == "BOOTS-DQN"}
    true = {r["setting"]: r["mean"] for r in rows if r["method"].startswith("BOOTS-DQN, true")}
    exact = [r["mean"] for r in rows if "exact Q*" in r["method"]]
    common = boots.keys() & true.keys()
    if not common or not exact:
        return None
    gap = max(abs(boots[s] - true[s]) for s in common)
    return {"model_gap": gap, "exact_q_low": min(exact), "small_gap": SMALL_GAP,
            "q_is_the_limit": gap < SMALL_GAP and min(exact) > 1 - SMALL_GAP}  # fmt: skip


def budget(data: dict) -> dict:
    """One budget's run settings and table."""
    cfg = data["config"]
    rows = table_rows(data)
    dqn = max((r for r in rows if r["method"] == "DQN"), key=lambda r: r["mean"])
    boots = max((r for r in rows if r["method"] == "BOOTS-DQN"), key=lambda r: r["mean"])
    return {
        "cfg": cfg, "rows": rows, "optimal_return": data["optimal_return"],
        "best_dqn": dqn, "best_boots": boots,
        "holds": boots["mean"] - boots["std"] > dqn["mean"] + dqn["std"],
        "diagnosis": diagnosis(rows),
    }  # fmt: skip


def context(results: dict[str, dict], where: dict) -> dict | None:
    """The default budget (``toy_boots``) and the long one (``toy_boots_long``) if present."""
    if "toy_boots" not in results:
        return None
    long = results.get("toy_boots_long")
    return {"default": budget(results["toy_boots"]), "long": long and budget(long)}
