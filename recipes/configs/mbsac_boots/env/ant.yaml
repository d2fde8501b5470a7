# @package _global_
# The authors' MBSAC settings for Ant-v5 (the authors' code, github.com/roosephu/boots): fixed alpha,
# policy updates per env step, Fixup width x blocks, policy width; 400k steps after 10k random.
env: Ant
total_frames: 400000
init_random_frames: 10000
sac:
  alpha_init: 0.05
  actor_cells: [256, 256]
mbsac:
  pretrain_steps: 10000
  policy_updates_per_step: 1
model:
  fixup_units: 500
  fixup_blocks: 1
# contact forces hidden from actor and critics, as in the authors' gym v2 observations, which
# held them as zeros (mujoco-py >= 2.0); the model still predicts them for the contact cost
agent_ignored_groups: [cfrc_ext]
