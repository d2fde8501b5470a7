# @package _global_
# Kept for earlier command lines: the same as env=hopper.
defaults:
  - /env/hopper
  - _self_
preset: hopper
