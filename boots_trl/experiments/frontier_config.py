"""Settings of the planner's compute-quality frontier (``recipes/planner_frontier.py``) and
their check, torch-free (the recipe answers ``--help`` and a bad setting before torch loads)."""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path

from boots_trl.compat import FRONTIER_KIND  # noqa: F401 (exported here too)
from boots_trl.config import ConfigError


@dataclass(frozen=True)
class FrontierConfig:
    """One agent (its trained runs, one dynamics, one horizon) under a grid of CEM searches.

    Every setting is a paired BOOTS ablation cell (``boots_trl.experiments.ablation``): the
    same seeded start states as the policy, the gain with its interval, the planner's
    milliseconds per action measured in the same process.
    """

    runs: tuple[str, ...] = ()  # run directories or evaluation bundles: the seeds of one agent
    label: str = ""  # the agent's name in the data file ("": env, algorithm, steps, dynamics, k)
    dynamics: str = "model"  # "model" (the run's own) or "oracle"
    horizon: int = 4  # k
    candidates: tuple[int, ...] = (32, 64, 128, 256, 500)
    iterations: tuple[int, ...] = (1, 2, 3, 5)
    keep_elites: tuple[bool, ...] = (True, False)  # on: min(elites, candidates - 1); off: 0
    init_std: tuple[float, ...] = (1.0,)  # the noise scale around the policy's action
    elite_fraction: float = 0.1  # elites = max(1, round(fraction x candidates))
    episodes: int = 5
    max_steps: int = 1000
    seed: int = 0
    threads: int = 1
    out_dir: str = "outputs/planner_frontier"  # one ablation folder per setting (resumable)
    data_file: str = ""  # "" = <out_dir>/planner_frontier.json; the agent entry is merged in


def setting_overrides(candidates: int, iterations: int, keep: bool, std: float, fraction: float):
    """The ablation's ``planner`` overrides of one grid point (``cem.*``)."""
    elites = max(1, round(fraction * candidates))
    kept = min(elites, candidates - 1) if keep else 0
    return (
        f"cem.num_candidates={candidates}",
        f"cem.num_iterations={iterations}",
        f"cem.num_elites={elites}",
        f"cem.keep_elites={kept}",
        f"cem.init_std={std}",
    )


def grid(cfg: FrontierConfig) -> list[tuple[str, ...]]:
    """Every setting's overrides, cheapest grid point first (kept elites need >= 2 iterations:
    a 1-iteration search keeps nothing, so it is listed once)."""
    points = []
    for n, i, keep, std in itertools.product(
        sorted(cfg.candidates), sorted(cfg.iterations), cfg.keep_elites, cfg.init_std
    ):
        overrides = setting_overrides(n, i, keep and i > 1, std, cfg.elite_fraction)
        if overrides not in points:
            points.append(overrides)
    return points


def setting_name(overrides: tuple[str, ...]) -> str:
    """``n500_i5_e50_k50_s1.0``: a setting's folder under ``out_dir``."""
    values = [o.split("=", 1)[1] for o in overrides]
    return "n{}_i{}_e{}_k{}_s{}".format(*values)


def validate(cfg: FrontierConfig) -> FrontierConfig:
    """One line naming the problem, before anything is evaluated or written."""
    from boots_trl.experiments.ablation_config import DYNAMICS

    if not cfg.runs:
        raise ConfigError("runs must name at least one run directory or bundle (the seeds)")
    missing = [r for r in cfg.runs if not (Path(r) / "config.json").is_file()]
    if missing:
        raise ConfigError(f"runs without config.json (not a run directory or bundle): {missing}")
    if cfg.dynamics not in DYNAMICS:
        raise ConfigError(f"dynamics must be one of {DYNAMICS}, got {cfg.dynamics!r}")
    if cfg.horizon < 1:
        raise ConfigError(f"horizon must be >= 1, got {cfg.horizon}")
    for key in ("candidates", "iterations", "keep_elites", "init_std"):
        if not getattr(cfg, key):
            raise ConfigError(f"{key} must list at least one value")
    if min(cfg.candidates) < 2 or min(cfg.iterations) < 1:
        raise ConfigError(
            f"candidates must be >= 2 and iterations >= 1, got {list(cfg.candidates)} / "
            f"{list(cfg.iterations)}"
        )
    if min(cfg.init_std) <= 0:
        raise ConfigError(f"init_std must be > 0, got {list(cfg.init_std)}")
    if not 0.0 < cfg.elite_fraction <= 1.0:
        raise ConfigError(f"elite_fraction must be in (0, 1], got {cfg.elite_fraction}")
    for key in ("episodes", "max_steps", "threads"):
        if getattr(cfg, key) < 1:
            raise ConfigError(f"{key} must be >= 1, got {getattr(cfg, key)}")
    from boots_trl.config import check_threads

    check_threads(cfg.threads)
    if Path(cfg.out_dir).is_file():
        raise ConfigError(f"out_dir={cfg.out_dir} is a file: pick a folder")
    data = Path(cfg.data_file) if cfg.data_file else None
    if data is not None and (data.is_dir() or data.suffix != ".json"):
        raise ConfigError(f"data_file={cfg.data_file} must be a .json file path")
    return cfg
