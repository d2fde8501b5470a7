#!/usr/bin/env bash
# The headline's training runs (`fig:comparison`): MBSAC on Humanoid-v5 at the authors'
# settings to 300k env steps, seeds 0, 1 and 2, one core each, no BOOTS while training
# (ALGO=sac: SAC at recipes/sac_boots.py's Humanoid defaults instead, for BOOTS-SAC; BOOTS
# is evaluated afterwards, by recipes/headline_boots.sh, on the evaluation bundles each run
# writes to <run>/bundles/ every 50k env steps; checkpoints every 10k, those at multiples of
# 50k kept). Starts each run in the background, niced (its scheduler group too), or carries it
# on (resume=true) where its run directory already holds one; a run that is already at its
# budget exits at once.
# Logs: $OUT/<run>.log.
#
#   bash recipes/headline_humanoid.sh                      # OUT=outputs/headline
#   OUT=/data/runs SEEDS="0 1" bash recipes/headline_humanoid.sh
#   ALGO=sac FRAMES=200000 bash recipes/headline_humanoid.sh   # SAC, for BOOTS-SAC
#   ENV_NAME=ant FRAMES=200000 SEEDS="0 1" bash recipes/headline_humanoid.sh  # Ant, the same way
#
# MBSAC: about 2 h per seed to 100k at 12-13 env steps/s on a shared 2-core-CPU core, 4 h or
# more to 200k (each bundle records its wall time). A run resumes only where its checkpoint
# (with the replay, ~0.6 GB at 200k) is: a run moved to another machine starts from zero.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-outputs/headline}
SEEDS=${SEEDS:-"0 1 2"}
FRAMES=${FRAMES:-300000}
PYTHON=${PYTHON:-python}
ALGO=${ALGO:-mbsac}  # mbsac (recipes/mbsac_boots.py) or sac (recipes/sac_boots.py)
ENV_NAME=${ENV_NAME:-humanoid}  # a recipes/configs/<ALGO>_boots/env/ preset: humanoid, ant, ...
case "$ALGO" in mbsac|sac) ;; *) echo "ALGO must be mbsac or sac, got '$ALGO'" >&2; exit 2;; esac
if [ ! -f "recipes/configs/${ALGO}_boots/env/$ENV_NAME.yaml" ]; then
  echo "ENV_NAME=$ENV_NAME: no recipes/configs/${ALGO}_boots/env/$ENV_NAME.yaml" >&2; exit 2
fi
mkdir -p "$OUT"
for seed in $SEEDS; do
  run="$OUT/${ALGO}_${ENV_NAME}_s$seed"
  if pgrep -f "run_dir=$run( |$)" > /dev/null; then
    echo "$run: already training"; continue
  fi
  resume=false; [ -f "$run/config.json" ] && resume=true
  # setsid gives the run a scheduler autogroup of its own, in which a nice value counts only
  # against the group's own processes: nice the group too (where the kernel has autogroups)
  setsid nohup bash -c 'echo 10 > /proc/self/autogroup 2> /dev/null; exec nice -n 10 "$@"' _ \
    "$PYTHON" "recipes/${ALGO}_boots.py" "env=$ENV_NAME" "seed=$seed" \
    "total_frames=$FRAMES" eval.boots=false threads=1 "run_dir=$run" "resume=$resume" \
    checkpoint_keep_every=50000 \
    >> "$run.log" 2>&1 < /dev/null &
  echo "$run: started (resume=$resume), log $run.log"
done
