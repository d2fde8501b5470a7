# @package _global_
# Kept for earlier command lines: the same as env=ant.
defaults:
  - /env/ant
  - _self_
preset: ant
