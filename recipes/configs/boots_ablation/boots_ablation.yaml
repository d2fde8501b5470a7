# recipes/boots_ablation.py. Schema and defaults: boots_trl.experiments.ablation.AblationConfig.
defaults:
  - boots_ablation_schema
  - /boots_hydra
  - _self_

hydra:
  help:
    app_name: boots_ablation
    header: |
      boots_ablation: BOOTS with the learned model vs the oracle, per planning horizon, on
      trained sac_boots / mbsac_boots runs (fig:oracle-planning, fig:ablation-horizon).
      python recipes/boots_ablation.py runs=[outputs/hc_s0,outputs/hc_s1] horizons=[1,2,4]
