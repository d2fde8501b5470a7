# @package _global_
# MBPO on HalfCheetah-v5 with the authors' settings (jannerm/mbpo examples/config/halfcheetah/0.py): G, model
# training interval, model retention, rollout-length schedule, SAC target entropy.
env: HalfCheetah
sac:
  target_entropy: "-3"
mbpo:
  updates_per_step: 40
  model_train_interval: 250
  model_retain_epochs: 1
  rollout_schedule: [20, 150, 1, 1]
