# recipes/mbsac_boots.py: MBSAC and BOOTS-MBSAC on MuJoCo (alg:mbsac). Schema and defaults:
# boots_trl.training.MbsacBootsConfig. Groups: env (the task, with the authors' per-env
# settings at paper scale: 400k steps after 10k random ones), preset (the budget).
defaults:
  - mbsac_boots_schema
  - env: halfcheetah
  - preset: default
  - /boots_hydra
  - _self_

hydra:
  help:
    app_name: mbsac_boots
    header: |
      mbsac_boots: train MBSAC on a MuJoCo task, evaluate MBSAC and BOOTS-MBSAC.
      python recipes/mbsac_boots.py env=halfcheetah preset=cpu seed=0 run_dir=outputs/mbsac_hc_s0
