# @package _global_
# Kept for earlier command lines: the same as env=humanoid.
defaults:
  - /env/humanoid
  - _self_
preset: humanoid
