# @package _global_
# The recipe's defaults: 3 seeds, 4000 trajectories per DQN (~10 minutes on 2 cores).
budget: default
