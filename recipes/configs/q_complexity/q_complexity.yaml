# recipes/q_complexity.py. Schema and defaults: boots_trl.experiments.q_complexity.QComplexityConfig.
defaults:
  - q_complexity_schema
  - /boots_hydra
  - _self_

hydra:
  help:
    app_name: q_complexity
    header: |
      q_complexity: exact pieces of Q* and pi* of RAND / SEMI-RAND MDPs (sec:random_mdp).
      python recipes/q_complexity.py num_mdps=100 horizons=[10]
