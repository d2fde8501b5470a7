# @package _global_
# The paper's scale (app:implement_toy): widths 2^4 .. 2^14, 1e6 trajectories (days on a CPU).
budget: paper
widths: [16, 64, 256, 1024, 4096, 16384]
boots_k: [1, 2, 3, 4, 5]
num_trajectories: 1000000
num_envs: 100
updates_per_batch: 1000  # one update per env step, as in the PyTorch tutorial
num_evals: 50
model_steps_per_eval: 5000
mb_trajectories: 20000
baseline_trajectories: 20000
baseline_iterations_per_batch: 1000  # M, G per env step, as in MBPO's Alg. 2
slbo_virtual_episodes: 1000
