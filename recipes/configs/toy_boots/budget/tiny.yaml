# @package _global_
# Seconds: one seed, one small DQN, two BOOTS horizons (the smoke test).
budget: tiny
seeds: [0]
widths: [16]
boots_width: 16
boots_k: [1, 2]
num_trajectories: 64
num_envs: 16
updates_per_batch: 4
num_evals: 2
eval_states: 512
planning_chunk: 256
planning_curve_states: 256
model_steps_per_eval: 20
mb_trajectories: 32
mb_model_steps_per_batch: 5
baseline_trajectories: 32
baseline_iterations_per_batch: 2
baseline_model_steps_per_batch: 5
slbo_virtual_episodes: 32
