# @package _global_
# MBPO on Walker2d-v5 with the authors' settings (jannerm/mbpo examples/config/walker2d/0.py): G, model
# training interval, model retention, rollout-length schedule, SAC target entropy.
env: Walker2d
sac:
  target_entropy: "-3"
mbpo:
  updates_per_step: 20
  model_train_interval: 250
  model_retain_epochs: 1
  rollout_schedule: [20, 150, 1, 1]
