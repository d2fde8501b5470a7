# @package _global_
# MBPO on Hopper-v5 with the authors' settings (jannerm/mbpo examples/config/hopper/0.py): G, model
# training interval, model retention, rollout-length schedule, SAC target entropy.
env: Hopper
sac:
  target_entropy: "-1"
mbpo:
  updates_per_step: 20
  model_train_interval: 250
  model_retain_epochs: 1
  rollout_schedule: [20, 150, 1, 15]
