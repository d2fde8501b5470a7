# recipes/toy_boots.py. Schema and defaults (= the default budget):
# boots_trl.experiments.toy.ToyBootsConfig. Group: budget (default, long, tiny, paper).
defaults:
  - toy_boots_schema
  - budget: default
  - /boots_hydra
  - _self_

hydra:
  help:
    app_name: toy_boots
    header: |
      toy_boots: DQN, BOOTS-DQN and model-based baselines on the paper's listed MDP
      against the exact optimum (fig:random-MDP). Default budget: ~10 minutes on 2 cores.
      python recipes/toy_boots.py budget=tiny seeds=[0] output_dir=/tmp/toy
