#!/usr/bin/env bash
# The headline's evaluation (`fig:comparison`): BOOTS-MBSAC (k = 4, the run's own model) vs
# MBSAC's deterministic policy at the evaluation bundles recipes/headline_humanoid.sh's runs
# write (<run>/bundles/, every 50k env steps), 5 paired 1000-step episodes per seed; then one
# data file per checkpoint for the results page, every row naming its bundle. ALGO=sac:
# BOOTS-SAC vs SAC on the runs `ALGO=sac bash recipes/headline_humanoid.sh` trains (the model
# trained alongside SAC), into humanoid_sac_boots_<steps>.json.
#
# Each bundle is first copied to docs/results/agents/<name>/ (a few MB; commit it), and the
# evaluation reads it from there, so anyone can rerun a cell from the repository alone:
#   python recipes/boots_ablation.py runs=[docs/results/agents/humanoid-mbsac-s0-100k] \
#     horizons=[4] dynamics=[model] episodes=5 max_steps=1000 planner.cem.search=fast
# SEARCH=fast (the library's default CEM search, 128 x 5) or SEARCH=paper (the authors' 500 x
# 5); a bundle keeps the search it was trained with otherwise. A bundle not written yet is
# skipped; a finished (bundle, k) cell is kept (the ablation resumes). Runs in the foreground;
# ~5-15 min per seed and checkpoint on one core with fast, ~15-45 with paper.
#
#   bash recipes/headline_boots.sh                          # OUT=outputs/headline
#   OUT=/data/runs FRAMES="100000 200000" bash recipes/headline_boots.sh
#   FRAMES=200000 HORIZONS="1 2 4 8" bash recipes/headline_boots.sh   # the horizon sweep
#   ENV_NAME=ant FRAMES="100000 200000" SEEDS="0 1" bash recipes/headline_boots.sh  # Ant's runs
#   python recipes/report.py                                 # then the page
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-outputs/headline}
SEEDS=${SEEDS:-"0 1 2"}
FRAMES=${FRAMES:-"100000 200000 300000"}
PYTHON=${PYTHON:-python}
RESULTS=${RESULTS:-docs/results}  # where the data files go
AGENTS=${AGENTS:-$RESULTS/agents}  # where the bundles go
EPISODES=${EPISODES:-5}
SEARCH=${SEARCH:-fast}  # the CEM search (boots_trl.planners.config.SEARCH_PRESETS)
MAX_STEPS=${MAX_STEPS:-1000}
HORIZONS=${HORIZONS:-4}  # planning horizons k (the table reads k = 4; others get their own table)
ALGO=${ALGO:-mbsac}  # mbsac or sac: whose runs (as recipes/headline_humanoid.sh names them)
case "$ALGO" in mbsac|sac) ;; *) echo "ALGO must be mbsac or sac, got '$ALGO'" >&2; exit 2;; esac
ENV_NAME=${ENV_NAME:-humanoid}  # whose env (as recipes/headline_humanoid.sh names the runs)
mkdir -p "$AGENTS"
for frames in $FRAMES; do
  tag=$frames; [ $((frames % 1000)) -eq 0 ] && tag="$((frames / 1000))k"
  name="${ENV_NAME}_${ALGO}_boots_$tag"
  results=()
  for seed in $SEEDS; do
    bundle="$ENV_NAME-$ALGO-s$seed-$tag"
    source="$OUT/${ALGO}_${ENV_NAME}_s$seed/bundles/$bundle"
    if [ ! -d "$AGENTS/$bundle" ]; then
      if [ ! -f "$source/checksums.json" ]; then
        echo "$name: no bundle $bundle yet"; continue
      fi
      "$PYTHON" -c "from boots_trl.training.bundle import publish_bundle; publish_bundle('$source', '$AGENTS/$bundle')"
      echo "$name: published $source to $AGENTS/$bundle (commit it)"
    fi
    out="$OUT/$name/s$seed"
    "$PYTHON" recipes/boots_ablation.py "runs=[$AGENTS/$bundle]" "horizons=[${HORIZONS// /,}]" "dynamics=[model]" \
      "episodes=$EPISODES" "max_steps=$MAX_STEPS" "planner.cem.search=$SEARCH" \
      "out_dir=$out" threads=1
    results+=("$out/results.json")
  done
  if [ "${#results[@]}" -gt 0 ]; then
    merge=$(IFS=,; echo "${results[*]}")
    "$PYTHON" recipes/boots_ablation.py "merge=[$merge]" "out_dir=$OUT/$name/merged"
    "$PYTHON" -m boots_trl.report.publish "$OUT/$name/merged/results.json" "$RESULTS/$name.json"
    echo "$name: $RESULTS/$name.json (${#results[@]} seed(s))"
  fi
done
