"""Sweeps on Ray: envs x seeds of sac_boots / mbsac_boots / mbpo_boots, then the BOOTS ablation.

Each (env, seed) is a Ray Tune trial training into ``<sweep_dir>/runs/<env>-seed<seed>``; a
trial whose worker dies is retried and resumes from its run directory's newest checkpoint; a
restarted sweep skips finished trials. The ablations of the finished runs follow as trials of
their own; all merge into ``<sweep_dir>/table.md``, ``results.json``, ``sweep.png`` and
TensorBoard (``tensorboard --logdir <sweep_dir>``: one run per trial, the summary beside).
The experiment lives in ``boots_trl.experiments.sweep``. Needs ``pip install -e ".[ray]"``.

    python recipes/sweep.py envs=[hopper,walker2d] seeds=[0,1] \\
        train_overrides=[total_frames=100000] ablation_overrides=[horizons=[1,2,4,8]]
    python recipes/sweep.py address=auto cpus_per_trial=2 ...   # a running Ray cluster
"""

from __future__ import annotations

from pathlib import Path

from boots_trl.config import compose_config, run_cli
from boots_trl.experiments.sweep import SweepConfig, run, validate

NAME = "sweep"
CONFIGS_ROOT = Path(__file__).resolve().parent / "configs"
CONFIG_DIR = CONFIGS_ROOT / NAME


def resolve_config(overrides: list[str]) -> SweepConfig:
    """The validated config for ``key=value`` overrides (tests, notebooks)."""
    return validate(compose_config(SweepConfig, NAME, CONFIG_DIR, overrides))


def main(cfg: SweepConfig, trainable=None) -> dict:
    """Run the sweep; print and return its summary (the merged table is printed too)."""
    result = run(cfg, CONFIGS_ROOT, trainable)
    if cfg.dry_run:
        print(f"{NAME}: dry run, {len(result['trial_configs'])} training trial config(s) check out")
        return result
    print(
        f"{NAME}: {len(result['training'])} run(s), {len(result['skipped'])} skipped as "
        f"finished, {result['seconds']:.0f} s; outputs in {cfg.sweep_dir}"
    )
    return result


if __name__ == "__main__":
    run_cli(NAME, SweepConfig, validate, main, CONFIG_DIR, dir_key="sweep_dir")
