# recipes/planner_frontier.py. Schema and defaults: boots_trl.experiments.frontier_config.FrontierConfig.
defaults:
  - planner_frontier_schema
  - /boots_hydra
  - _self_

hydra:
  help:
    app_name: planner_frontier
    header: |
      planner_frontier: BOOTS's paired gain against its ms per action over a grid of CEM
      searches (candidates x iterations x kept elites x noise scale) on one agent's runs.
      python recipes/planner_frontier.py runs=[RUN_OR_BUNDLE,...] dynamics=model horizon=4
