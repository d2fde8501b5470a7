# @package _global_
# SAC on Humanoid-v5: the recipe's defaults (100k steps, 5k uniform-random first).
env: Humanoid
