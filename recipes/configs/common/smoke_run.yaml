# @package _global_
# The smoke-test run sac_boots and mbsac_boots share: a few hundred steps, tiny networks,
# tiny CEM, one evaluation and checkpoints every 100 steps.
total_frames: 200
init_random_frames: 100
max_episode_steps: 100
frames_per_batch: 50
buffer_size: 10000
checkpoint_interval: 100
sac:
  actor_cells: [32, 32]
  qvalue_cells: [32, 32]
  compile: false  # ~10 s of compiling for 100 updates (tests/recipes/test_sac_boots.py covers it)
eval:
  interval: 200
  episodes: 1
  max_steps: 50
  boots_episodes: 1
  planner:
    cem:
      num_candidates: 16
      num_iterations: 2
      num_elites: 4
      keep_elites: 2  # of the 4 elites
    compile: false  # seconds of compiling for a 50-step episode (tests/planners/test_boots.py covers it)
