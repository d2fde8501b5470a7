# @package _global_
# The env's settings as they stand (paper scale).
preset: default
