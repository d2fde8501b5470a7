# @package _global_
# Kept for earlier command lines: the same as env=walker2d.
defaults:
  - /env/walker2d
  - _self_
preset: walker2d
