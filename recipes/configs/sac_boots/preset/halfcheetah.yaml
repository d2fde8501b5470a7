# @package _global_
# Kept for earlier command lines: the same as env=halfcheetah.
defaults:
  - /env/halfcheetah
  - _self_
preset: halfcheetah
