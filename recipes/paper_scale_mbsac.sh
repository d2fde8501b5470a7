#!/usr/bin/env bash
# Paper-scale MBSAC + BOOTS-MBSAC (`sec:mbsac`): Humanoid-v5 and Ant-v5, 400k env steps,
# 5 seeds each, all runs at once (one thread each) on one GPU machine, then the BOOTS
# ablation (learned model, k = 1..16; oracle at k = 4) on the final checkpoints.
# Expected wall time and what it was estimated from: docs/results.md (MBSAC section).
#
#   bash recipes/paper_scale_mbsac.sh                 # DEVICE=cuda, ENVS="humanoid ant"
#   DEVICE=cpu SEEDS="0 1" ENVS=ant bash recipes/paper_scale_mbsac.sh
#
# Interrupted runs continue with RESUME=true (checkpoints every 10k steps). DRY_RUN=1 prints
# the commands instead of running them.
set -euo pipefail
cd "$(dirname "$0")/.."
DEVICE=${DEVICE:-cuda}
SEEDS=${SEEDS:-"0 1 2 3 4"}
ENVS=${ENVS:-"humanoid ant"}
OUT=${OUT:-outputs/paper_scale}
RESUME=${RESUME:-false}
if [ -n "${DRY_RUN:-}" ]; then
  for env in $ENVS; do for seed in $SEEDS; do
    echo "python recipes/mbsac_boots.py preset=$env seed=$seed device=$DEVICE threads=1" \
      "eval.interval=50000 eval.episodes=5 eval.boots_episodes=1 resume=$RESUME" \
      "run_dir=$OUT/mbsac_${env}_s${seed}"
  done; done
  exit 0
fi
mkdir -p "$OUT"

pids=()
for env in $ENVS; do
  for seed in $SEEDS; do
    run="$OUT/mbsac_${env}_s${seed}"
    python recipes/mbsac_boots.py "preset=$env" "seed=$seed" "device=$DEVICE" threads=1 \
      eval.interval=50000 eval.episodes=5 eval.boots_episodes=1 "resume=$RESUME" \
      "run_dir=$run" > "$run.log" 2>&1 &
    pids+=($!)
  done
done
status=0
for pid in "${pids[@]}"; do wait "$pid" || status=1; done
if [ "$status" -ne 0 ]; then echo "a training run failed: see $OUT/*.log" >&2; exit 1; fi

for env in $ENVS; do
  runs=""
  for seed in $SEEDS; do runs="$runs,$OUT/mbsac_${env}_s${seed}"; done
  runs=${runs#,}
  python recipes/boots_ablation.py "runs=$runs" horizons=1,2,4,8,16 dynamics=model \
    max_steps=1000 "device=$DEVICE" "out_dir=$OUT/ablation_${env}_model" &
  python recipes/boots_ablation.py "runs=$runs" horizons=4 dynamics=model,oracle \
    max_steps=300 "device=$DEVICE" "out_dir=$OUT/ablation_${env}_oracle" &
done
wait
echo "done: $OUT"
