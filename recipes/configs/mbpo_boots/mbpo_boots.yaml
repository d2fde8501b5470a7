# recipes/mbpo_boots.py: MBPO and BOOTS-MBPO on MuJoCo. Schema and defaults:
# boots_trl.training.MbpoBootsConfig. Groups: env (the authors' per-env MBPO settings, from
# jannerm/mbpo examples/config/*/0.py; docs/mbpo.md), preset (the budget).
defaults:
  - mbpo_boots_schema
  - env: halfcheetah
  - preset: default
  - /boots_hydra
  - _self_

hydra:
  help:
    app_name: mbpo_boots
    header: |
      mbpo_boots: train MBPO (SAC on branched rollouts of a probabilistic ensemble) on a MuJoCo
      task, evaluate MBPO and BOOTS-MBPO (k = 4, the ensemble as model, the SAC critics).
      python recipes/mbpo_boots.py env=hopper preset=cpu seed=0 run_dir=outputs/mbpo_hop_s0
