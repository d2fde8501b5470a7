# @package _global_
# What this project's 2-core CPU affords: 50k steps, 1 policy update per env step instead of 8.
preset: cpu
total_frames: 50000
mbsac:
  policy_updates_per_step: 1
eval:
  interval: 10000
