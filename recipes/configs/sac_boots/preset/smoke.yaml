# @package _global_
# A few hundred steps, tiny networks and a tiny CEM: the recipe smoke test.
defaults:
  - /smoke_run
  - _self_
preset: smoke
sac:
  batch_size: 32
model:
  cells: [32, 32]
  steps_per_fit: 20
  batch_size: 32
