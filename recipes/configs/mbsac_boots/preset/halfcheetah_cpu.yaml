# @package _global_
# Kept for earlier command lines: env=halfcheetah preset=cpu.
defaults:
  - /env/halfcheetah
  - cpu
  - _self_
preset: halfcheetah_cpu
