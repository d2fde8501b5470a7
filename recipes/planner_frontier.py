"""The planner's compute-quality frontier on one agent: BOOTS's paired gain against its
milliseconds per action over a grid of CEM searches, as a data file for the results page.

    python recipes/planner_frontier.py runs=[docs/results/agents/humanoid-mbsac-s0-100k] \\
        dynamics=model horizon=4 data_file=docs/results/planner_frontier.json
    python recipes/planner_frontier.py runs=[...] candidates=[64,500] iterations=[2,5]

Every grid point is a resumable paired ablation under ``out_dir``; the experiment lives in
``boots_trl.experiments.frontier``.
"""

from __future__ import annotations

from pathlib import Path

from boots_trl.config import compose_config, run_cli
from boots_trl.experiments.frontier_config import FrontierConfig, validate

NAME = "planner_frontier"
CONFIG_DIR = Path(__file__).resolve().parent / "configs" / NAME


def resolve_config(overrides: list[str]) -> FrontierConfig:
    """The validated config for ``key=value`` overrides (tests, notebooks)."""
    return validate(compose_config(FrontierConfig, NAME, CONFIG_DIR, overrides))


def main(cfg: FrontierConfig) -> dict:
    """Evaluate every grid point, merge the agent into the data file, print its points."""
    from boots_trl.experiments.frontier import run  # torch: after the check

    result = run(cfg)
    entry = result["entry"]
    print(f"{NAME}: {entry['label']}: {len(entry['points'])} searches -> {result['data_file']}")
    for p in entry["points"]:
        gain = "n/a" if p["gain"] is None else f"{100 * p['gain']:+.1f}%"
        print(
            f"  {p['num_candidates']:>4} x {p['num_iterations']} (kept {p['keep_elites']}, "
            f"std {p['init_std']}): {p['ms_per_action']:.0f} ms/action, gain {gain}"
        )
    return result


if __name__ == "__main__":
    run_cli(NAME, FrontierConfig, validate, main, CONFIG_DIR, dir_key="out_dir")
