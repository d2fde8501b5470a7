# @package _global_
# Hydra settings every recipe shares (included by each primary config): no output folders or
# log files of Hydra's own (a run's directory is the recipe's `run_dir`), the joblib launcher
# for -m (one process per job), plain logging so progress bars stay intact.
defaults:
  - override /hydra/launcher: joblib
  - override /hydra/job_logging: none
  - override /hydra/hydra_logging: none

hydra:
  output_subdir: null
  run:
    dir: .
  sweep:
    dir: .
    subdir: .
  job:
    chdir: false
  launcher:
    n_jobs: -1
  help:
    footer: |
      Overrides are section.key=value (e.g. eval.planner.horizon=8); groups are group=option.
      --cfg job prints the resolved config; -m runs a sweep (seed=0,1), one process per job,
      each job in <run dir>/<its overrides>. Docs: docs/usage.md.
