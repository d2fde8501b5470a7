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
# the training commands instead of running them. TRAIN_EXTRA (more training overrides),
# HORIZONS, MODEL_STEPS and ORACLE_STEPS exist so that CI can run the whole script on a tiny
# budget (tests/recipes/test_paper_scale_mbsac.py).
set -euo pipefail
cd "$(dirname "$0")/.."
DEVICE=${DEVICE:-cuda}
SEEDS=${SEEDS:-"0 1 2 3 4"}
ENVS=${ENVS:-"humanoid ant"}
OUT=${OUT:-outputs/paper_scale}
RESUME=${RESUME:-false}
TRAIN_EXTRA=${TRAIN_EXTRA:-}
HORIZONS=${HORIZONS:-1,2,4,8,16}
MODEL_STEPS=${MODEL_STEPS:-1000}
ORACLE_STEPS=${ORACLE_STEPS:-300}
if [ -n "${DRY_RUN:-}" ]; then
  for env in $ENVS; do for seed in $SEEDS; do
    echo "python recipes/mbsac_boots.py env=$env seed=$seed device=$DEVICE threads=1" \
      "eval.interval=50000 eval.episodes=5 eval.boots_episodes=1 resume=$RESUME" \
      "run_dir=$OUT/mbsac_${env}_s${seed}" $TRAIN_EXTRA
  done; done
  exit 0
fi
mkdir -p "$OUT"

pids=()
for env in $ENVS; do
  for seed in $SEEDS; do
    run="$OUT/mbsac_${env}_s${seed}"
    python recipes/mbsac_boots.py "env=$env" "seed=$seed" "device=$DEVICE" threads=1 \
      eval.interval=50000 eval.episodes=5 eval.boots_episodes=1 "resume=$RESUME" \
      "run_dir=$run" $TRAIN_EXTRA > "$run.log" 2>&1 &
    pids+=($!)
  done
done
status=0
for pid in "${pids[@]}"; do wait "$pid" || status=1; done
if [ "$status" -ne 0 ]; then echo "a training run failed: see $OUT/*.log" >&2; exit 1; fi

# one ablation job per run (model: k = 1..16 over full episodes; oracle: k = 4, 300 steps),
# all at once, then one merged table per env
pids=()
for env in $ENVS; do
  for seed in $SEEDS; do
    run="$OUT/mbsac_${env}_s${seed}"
    ( python recipes/boots_ablation.py "runs=$run" "horizons=$HORIZONS" dynamics=model \
        "max_steps=$MODEL_STEPS" "device=$DEVICE" "out_dir=${run}_ablation_model" &&
      python recipes/boots_ablation.py "runs=$run" horizons=4 dynamics=model,oracle \
        "max_steps=$ORACLE_STEPS" "device=$DEVICE" "out_dir=${run}_ablation_oracle" \
    ) > "${run}_ablation.log" 2>&1 &
    pids+=($!)
  done
done
for pid in "${pids[@]}"; do wait "$pid" || status=1; done
if [ "$status" -ne 0 ]; then echo "an ablation failed: see $OUT/*_ablation.log" >&2; exit 1; fi
for env in $ENVS; do
  for kind in model oracle; do
    merge=""
    for seed in $SEEDS; do merge="$merge,$OUT/mbsac_${env}_s${seed}_ablation_${kind}/results.json"; done
    python recipes/boots_ablation.py "merge=${merge#,}" "out_dir=$OUT/ablation_${env}_${kind}"
  done
done
echo "done: $OUT"
