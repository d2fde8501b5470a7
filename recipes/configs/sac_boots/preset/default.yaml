# @package _global_
# The recipe's defaults as they stand (100k env steps, evaluations every 10k).
preset: default
