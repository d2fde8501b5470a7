# @package _global_
# The env's settings as they stand (the recipe's 100k env steps).
preset: default
