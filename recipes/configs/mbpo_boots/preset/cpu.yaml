# @package _global_
# What this project's 2-core CPU affords: 1 SAC update per env step (not 20-40) and 10k model
# rollouts per round (not 100k); everything else as the env's settings.
preset: cpu
mbpo:
  updates_per_step: 1
  rollout_batch_size: 10000
  model_train_steps: 1000  # per model round, before early stopping ends it
