# @package _global_
# The shared smoke run with a tiny ensemble and tiny rollout rounds.
defaults:
  - /smoke_run
  - _self_
preset: smoke
model:
  ensemble_members: 3
  ensemble_elites: 2
  ensemble_hidden: 16
  ensemble_layers: 2
  batch_size: 32
mbpo:
  model_train_interval: 50
  rollout_batch_size: 32
  epoch_length: 100
  rollout_schedule: [0, 2, 1, 3]
  updates_per_step: 0.5
  model_train_steps: 10
