#!/usr/bin/env bash
# The headline's evaluation (`fig:comparison`): BOOTS-MBSAC (k = 4, the run's own model) vs
# MBSAC's deterministic policy at saved checkpoints of recipes/headline_humanoid.sh's runs, 5
# paired 1000-step episodes per seed; then one data file per checkpoint for the results page.
# A checkpoint not written yet is skipped; a finished (checkpoint, seed) cell is kept (the
# ablation resumes). Runs in the foreground; ~15-45 min per seed and checkpoint on one core.
#
#   bash recipes/headline_boots.sh                          # OUT=outputs/headline
#   OUT=/data/runs FRAMES="50000 100000" bash recipes/headline_boots.sh
#   python recipes/report.py                                 # then the page
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-outputs/headline}
SEEDS=${SEEDS:-"0 1"}
FRAMES=${FRAMES:-"100000 200000 300000"}
PYTHON=${PYTHON:-python}
RESULTS=${RESULTS:-docs/results}  # where the data files go
EPISODES=${EPISODES:-5}
MAX_STEPS=${MAX_STEPS:-1000}
for frames in $FRAMES; do
  tag=$frames; [ $((frames % 1000)) -eq 0 ] && tag="$((frames / 1000))k"
  name="boots_mbsac_humanoid_$tag"
  results=()
  for seed in $SEEDS; do
    run="$OUT/mbsac_humanoid_s$seed"
    name_of=$(printf "checkpoint-%012d" "$frames")
    if [ ! -f "$run/checkpoints/$name_of/checksums.json" ] && [ ! -f "$run/kept/$name_of/checksums.json" ]; then
      echo "$name: $run has no checkpoint at $frames env steps yet"; continue
    fi
    out="$OUT/$name/s$seed"
    "$PYTHON" recipes/boots_ablation.py "runs=[$run]" "horizons=[4]" "dynamics=[model]" \
      "episodes=$EPISODES" "max_steps=$MAX_STEPS" "checkpoint_frames=$frames" "out_dir=$out" threads=1
    results+=("$out/results.json")
  done
  if [ "${#results[@]}" -gt 0 ]; then
    merge=$(IFS=,; echo "${results[*]}")
    "$PYTHON" recipes/boots_ablation.py "merge=[$merge]" "out_dir=$OUT/$name/merged"
    cp "$OUT/$name/merged/results.json" "$RESULTS/$name.json"
    echo "$name: $RESULTS/$name.json (${#results[@]} seed(s))"
  fi
done
