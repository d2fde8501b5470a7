# recipes/training_curves.py. Schema and defaults: boots_trl.experiments.curves.CurvesConfig.
defaults:
  - training_curves_schema
  - /boots_hydra
  - _self_

hydra:
  help:
    app_name: training_curves
    header: |
      training_curves: evaluation returns and critic loss of saved runs, as a data file.
      python recipes/training_curves.py runs=[RUN_DIR,...] out=docs/results/NAME.json
