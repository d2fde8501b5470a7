# @package _global_
# MBPO on Humanoid-v5 with the authors' settings (jannerm/mbpo examples/config/humanoid/0.py): G, model
# training interval, model retention, rollout-length schedule, SAC target entropy.
# The authors truncate Humanoid's observation to 45 entries; this project keeps the full
# observation plus x (docs/mujoco.md). Their Humanoid model is 400 wide.
env: Humanoid
sac:
  target_entropy: "-2"
mbpo:
  updates_per_step: 20
  model_train_interval: 1000
  model_retain_epochs: 5
  rollout_schedule: [20, 300, 1, 20]
model:
  ensemble_hidden: 400
# contact forces (up to ~5e3) hidden from actor and critics, as in the authors' gym v2
# observations, which held them as zeros (mujoco-py >= 2.0); the model still predicts them
agent_ignored_groups: [cfrc_ext]
