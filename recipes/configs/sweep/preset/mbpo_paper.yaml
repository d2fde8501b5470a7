# @package _global_
# Paper-scale MBPO + BOOTS-MBPO (issue 13) on one GPU machine: five envs x 2 seeds with the
# authors' per-env settings (recipes/configs/mbpo_boots/env/*), G = 40 / 20, 100k model
# rollouts per step, to the step counts of MBPO's published curves (Hopper 125k, the rest
# 300k; public MBPO returns at 100k / 200k / 300k: Janner et al. 2019, jannerm/mbpo), BOOTS evaluated
# along training (eval.boots, k = 4, every 25k steps), then the ablation (learned ensemble vs
# oracle, k = 1, 2, 4, 8) on every final checkpoint. Ten trials share the GPU (0.1 each, one
# CPU each). Wall time and what it was estimated from: docs/mbpo.md.
#   python recipes/sweep.py preset=mbpo_paper dry_run=true      # check every trial's config
#   python recipes/sweep.py preset=mbpo_paper                   # run (resumable: rerun it)
preset: mbpo_paper
recipe: mbpo_boots
envs: [halfcheetah, hopper, walker2d, ant, humanoid]
seeds: [0, 1]
train_overrides:
  - preset=default
  - device=cuda
  - total_frames=300000
  - eval.interval=25000
  - eval.episodes=5
  - eval.boots=true
  - eval.boots_episodes=1
env_overrides:
  - hopper:total_frames=125000
ablation_overrides:
  - horizons=[1,2,4,8]
  - dynamics=[model,oracle]
  - max_steps=1000
sweep_dir: outputs/mbpo_paper
cpus_per_trial: 1
gpus_per_trial: 0.1
