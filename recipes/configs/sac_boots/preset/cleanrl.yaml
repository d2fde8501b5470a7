# @package _global_
# CleanRL's sac_continuous_action settings, as far as SACConfig has them (docs/sac.md).
preset: cleanrl
init_random_frames: 5000  # learning_starts: uniform-random actions, no updates
sac:
  lr: 3.0e-4  # policy_lr: the actor's Adam rate
  qvalue_lr: 1.0e-3  # q_lr: the twin critics' Adam rate
  alpha_lr: 1.0e-3  # q_lr again: CleanRL's temperature optimiser uses the critics' rate
  alpha_init: 1.0  # log_alpha starts at 0, tuned towards target entropy -dim(A)
  batch_size: 256  # batch_size
  tau: 5.0e-3  # tau: soft target update
  gamma: 0.99  # gamma
  actor_update_every: 2  # policy_frequency: 2 actor + alpha steps on every second update
