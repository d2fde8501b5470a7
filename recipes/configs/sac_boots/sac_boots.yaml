# recipes/sac_boots.py: SAC and BOOTS-SAC on MuJoCo. Schema and defaults:
# boots_trl.training.SacBootsConfig. Groups: env (the MuJoCo task), preset (the budget).
defaults:
  - sac_boots_schema
  - env: halfcheetah
  - preset: default
  - /boots_hydra
  - _self_

hydra:
  help:
    app_name: sac_boots
    header: |
      sac_boots: train SAC on a MuJoCo task, evaluate SAC and BOOTS-SAC (alg:boots).
      python recipes/sac_boots.py env=hopper eval.planner.horizon=8 seed=1 run_dir=outputs/hopper_s1
