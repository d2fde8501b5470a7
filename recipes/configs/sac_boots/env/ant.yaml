# @package _global_
# SAC on Ant-v5: the recipe's defaults (100k steps, 5k uniform-random first).
env: Ant
# contact forces hidden from actor and critics, as in the authors' gym v2 observations, which
# held them as zeros (mujoco-py >= 2.0); the model still predicts them for the contact cost
agent_ignored_groups: [cfrc_ext]
