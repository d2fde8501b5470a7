# @package _global_
# MBPO on Ant-v5 with the authors' settings (jannerm/mbpo examples/config/ant/0.py): G, model
# training interval, model retention, rollout-length schedule, SAC target entropy.
# The authors truncate Ant's observation (contact forces dropped); this project keeps the full
# gymnasium-v5 observation plus x (docs/mujoco.md): a difference, on purpose.
env: Ant
sac:
  target_entropy: "-4"
mbpo:
  updates_per_step: 20
  model_train_interval: 250
  model_retain_epochs: 1
  rollout_schedule: [20, 100, 1, 25]
