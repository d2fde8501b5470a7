# @package _global_
# The paper's update rate: one DQN update per environment step (the PyTorch tutorial's,
# 320 per batch of 32 episodes), 5 seeds, 4000 trajectories per DQN (~40 minutes on 1 core).
# BOOTS-DQN k = 3 reaches >= 0.97 of the optimum here (docs/results.md, issue 16).
budget: long
seeds: [0, 1, 2, 3, 4]
updates_per_batch: 320
