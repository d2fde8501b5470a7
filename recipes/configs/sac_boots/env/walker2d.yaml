# @package _global_
# SAC on Walker2d-v5: the recipe's defaults (100k steps, 5k uniform-random first).
env: Walker2d
