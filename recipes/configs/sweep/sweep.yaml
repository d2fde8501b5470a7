# recipes/sweep.py. Schema and defaults: boots_trl.experiments.sweep.SweepConfig.
defaults:
  - sweep_schema
  - preset: none
  - /boots_hydra
  - _self_

hydra:
  help:
    app_name: sweep
    header: |
      sweep: envs x seeds of a training recipe on Ray Tune (a local instance, one trial per
      core, or a cluster with address=...), then boots_ablation on every run, merged into
      one table and figure. Needs: pip install -e ".[ray]".
      python recipes/sweep.py envs=[hopper,walker2d] seeds=[0,1] train_overrides=[total_frames=100000]
      python recipes/sweep.py preset=mbpo_paper dry_run=true   # a prepared sweep: check it first
