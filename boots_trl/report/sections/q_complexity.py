"""`sec:random_mdp`: the pieces of Q* and pi* of RAND / SEMI-RAND MDPs (``q_complexity``)."""

from __future__ import annotations

AGREEMENT_STANDARD_ERRORS = 2.0  # a share agrees with the paper's within this many SEs


def share(horizon: dict, generator: str) -> dict:
    """The share of MDPs above the paper's threshold, with its binomial standard error."""
    above = horizon[generator]["above_threshold"]
    return {"fraction": above["fraction"], "std_error": above["std_error"]}


def gap(measured: dict, paper: float) -> float:
    """How many standard errors the measured share lies above the paper's."""
    return (measured["fraction"] - paper) / measured["std_error"]


def context(results: dict[str, dict], where: dict) -> dict | None:
    """The table's numbers per reading of "H = 10" (T = 10, T = 11) and each share's gap."""
    data = results.get("q_complexity")
    if data is None:
        return None
    paper = data["paper"]
    readings = {}
    for name, horizon in (("t10", data["horizons"]["10"]), ("t11", data["horizons"]["11"])):
        listed = horizon["listed_mdp"]["as_printed"]
        rand, semi = share(horizon, "rand"), share(horizon, "semi_rand")
        readings[name] = {
            "rand": rand,
            "semi_rand": semi,
            "rand_gap": gap(rand, paper["rand_fraction_above_100"]),
            "semi_gap": gap(semi, paper["semi_rand_fraction_above_1000"]),
            "semi_median": horizon["semi_rand"]["policy_pieces_median"],
            "policy_pieces": listed["policy_pieces"],
            "q_pieces": listed["q_pieces_per_action"],
            "optimal_return": listed["optimal_return"],
        }
    return {
        "paper": paper,
        "n": data["config"]["num_mdps"],
        "agreement_se": AGREEMENT_STANDARD_ERRORS,
        **readings,
    }
