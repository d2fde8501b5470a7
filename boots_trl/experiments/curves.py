"""Training curves of saved runs as a data file: evaluation returns and the critic's loss of
each run directory, read from its TensorBoard events, for the results page.

``collect(cfg)`` writes ``cfg.out`` (one record per run: recipe, env, seed, the settings that
tell runs apart, every evaluation, the critic loss's median per window, the training wall
time from the event timestamps) with its provenance; ``recipes/report.py`` renders it.
"""

from __future__ import annotations

import json
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

from boots_trl.compat import CURVES_KIND, stamp
from boots_trl.config import ConfigError, check_output_path
from boots_trl.training.run_dir import tensorboard_dir, training_seconds

CRITIC_LOSS = "loss/qvalue"  # the SAC critic loss (TD error squared), one point per batch
EVAL_TAGS = {
    "policy_return": "eval/policy_return",
    "stochastic_return": "eval/stochastic_return",
    "episode_length": "eval/episode_length",
}


@dataclass(frozen=True)
class CurvesConfig:
    """Runs to read (run directories of the online trainer) and the data file to write."""

    runs: tuple[str, ...] = ()
    out: str = "docs/results/training_curves.json"
    window: int = 10_000  # env steps per critic-loss median


def validate(cfg: CurvesConfig) -> CurvesConfig:
    """Every run must be a trainer run directory with TensorBoard events; ``out`` a new file
    (a data file already there is never replaced)."""
    if not cfg.runs:
        raise ConfigError("runs=[...] must name at least one run directory")
    if cfg.window < 1:
        raise ConfigError(f"window must be >= 1 env step, got {cfg.window}")
    check_output_path(cfg.out, "out", kind="file")
    if Path(cfg.out).exists():
        raise ConfigError(
            f"out={cfg.out} already exists: give a new file name (or remove that file first)"
        )
    for run in cfg.runs:
        if not (Path(run) / "config.json").is_file():
            raise ConfigError(f"runs: {run} has no config.json (not a training run directory)")
        if not list(tensorboard_dir(run).glob("events.out.tfevents.*")):
            raise ConfigError(f"runs: {run} has no TensorBoard events in {tensorboard_dir(run)}")
    return cfg


# SAC settings named in a run's label when set (None: the run used ``sac.lr`` for them)
LABELLED_SAC_RATES = {"qvalue_lr": "critic lr", "alpha_lr": "alpha lr"}


def setting_label(config: dict) -> str:
    """What tells these runs apart on the page: the observation the actor and critics see,
    and the critics' / temperature's own learning rates and a delayed actor where set."""
    hidden = config.get("agent_ignored_groups") or []
    sac = config.get("sac") or {}
    parts = [f"{name} {sac[key]:g}" for key, name in LABELLED_SAC_RATES.items() if sac.get(key)]
    if sac.get("actor_update_every", 1) != 1:
        parts.append(f"actor every {sac['actor_update_every']} updates")
    return ", ".join([f"{', '.join(hidden)} hidden" if hidden else "full observation", *parts])


def window_medians(points: list[tuple[int, float]], window: int, frames: int) -> list[dict]:
    """``[{"frames": end of window, "median": ...}]`` of ``(step, value)`` points, complete
    windows only (those ending at or before ``frames``, the steps the run has made)."""
    groups: dict[int, list[float]] = {}
    for step, value in points:
        groups.setdefault((step - 1) // window, []).append(value)
    return [
        {"frames": (k + 1) * window, "median": statistics.median(v), "points": len(v)}
        for k, v in sorted(groups.items())
        if (k + 1) * window <= frames
    ]


def episode_returns(run_dir: str) -> dict[int, dict[str, list[float]]]:
    """``{env step: {"policy": [returns], "stochastic": [returns]}}`` of every evaluation in
    the run's ``evaluations.json`` (empty when the run has none)."""
    from boots_trl.training.run_dir import EVALUATIONS_FILE

    path = Path(run_dir) / EVALUATIONS_FILE
    if not path.is_file():
        return {}
    stored = json.loads(path.read_text())
    return {
        int(e["frames"]): {
            kind: [float(ep["return"]) for ep in episodes]
            for kind, episodes in e.get("episodes", {}).items()
        }
        for e in stored.get("evaluations", [])
    }


def read_run(run_dir: str, window: int) -> dict:
    """One run's record (see the module docstring)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from boots_trl.training.run_dir import read_config_json

    stored = read_config_json(Path(run_dir) / "config.json")
    config = stored["config"]
    events = EventAccumulator(str(tensorboard_dir(run_dir)), size_guidance={"scalars": 0})
    events.Reload()
    tags = set(events.Tags()["scalars"])
    scalars = {tag: events.Scalars(tag) for tag in tags}
    evals: dict[int, dict] = {}
    for key, tag in EVAL_TAGS.items():
        for e in scalars.get(tag, []):
            evals.setdefault(int(e.step), {"frames": int(e.step)})[key] = float(e.value)
    for step, episodes in episode_returns(run_dir).items():
        if step in evals:
            evals[step].update({f"{kind}_episodes": v for kind, v in episodes.items()})
    loss = [(int(e.step), float(e.value)) for e in scalars.get(CRITIC_LOSS, [])]
    frames = max((int(e.step) for series in scalars.values() for e in series), default=0)
    return {
        "run": Path(run_dir).name,
        "recipe": stored.get("recipe"),
        "env": config.get("env"),
        "seed": config.get("seed"),
        "setting": setting_label(config),
        "total_frames": config.get("total_frames"),
        "frames": frames,
        "wall_seconds": training_seconds(run_dir),
        "evals": [evals[k] for k in sorted(evals)],
        "critic_loss": window_medians(loss, window, frames),
        "config": config,
    }


def collect(cfg: CurvesConfig) -> dict:
    """Read every run and write the data file; the payload."""
    from boots_trl.provenance import provenance
    from boots_trl.training.run_dir import write_atomic

    cfg = validate(cfg)
    start = time.perf_counter()
    runs = [read_run(run, cfg.window) for run in cfg.runs]
    payload = stamp({"window": cfg.window, "runs": runs}, CURVES_KIND)
    payload["provenance"] = provenance(time.perf_counter() - start)
    write_atomic(cfg.out, json.dumps(payload, indent=1) + "\n")
    return payload


__all__ = [
    "CurvesConfig",
    "collect",
    "episode_returns",
    "read_run",
    "setting_label",
    "validate",
    "window_medians",
]
