# @package _global_
# The shared smoke run with a tiny Fixup model and tiny MBSAC batches.
defaults:
  - /smoke_run
  - _self_
preset: smoke
model:
  fixup_units: 32
  fixup_blocks: 1
mbsac:
  pretrain_steps: 20
  policy_updates_per_step: 0.5
  real_batch_size: 16
  virtual_starts: 8
