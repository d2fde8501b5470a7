#!/usr/bin/env bash
# The GPU path in one script (issue 15), under 8 minutes on one GPU: the smoke runs of every
# MuJoCo recipe with device=cuda, bench/planner.py --device cuda, and the SAC update bench
# with and without torch.compile / CUDA graphs. Prints the machine and every figure; each
# step's full log goes to $OUT/<step>.log.
#
#   bash bench/gpu_wheels.sh                 # here, with the package registries: ./.whl
#   bash bench/gpu_check.sh                  # on the GPU machine (carry .whl along)
#   DEVICE=cpu QUICK=1 bash bench/gpu_check.sh   # the same steps on a CPU (CI-sized check)
set -uo pipefail
cd "$(dirname "$0")/.."
export PYTHONUNBUFFERED=1 MUJOCO_GL=${MUJOCO_GL:-egl}
PY=${PYTHON:-python3}
DEVICE=${DEVICE:-cuda}
OUT=${OUT:-/tmp/gpu_check}
mkdir -p "$OUT"
if ! "$PY" -c "import torchrl, hydra, mujoco, boots_trl.envs" 2>/dev/null; then
  # a bare GPU image: the carried wheels, then this checkout, into /tmp/site (no network)
  "$PY" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
    --target /tmp/site .whl/*.whl || exit 1
  export PYTHONPATH=/tmp/site${PYTHONPATH:+:$PYTHONPATH}
  "$PY" -m pip install -q --no-index --no-deps --no-build-isolation --no-cache-dir \
    --target /tmp/site . || exit 1
fi
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader 2>/dev/null
"$PY" -c "import sys; sys.path.insert(0, 'bench'); from machine import describe_machine; print(describe_machine())"
"$PY" -c "import torch, torchrl, tensordict; print('torch', torch.__version__, 'cuda', torch.version.cuda, 'torchrl', torchrl.__version__, 'tensordict', tensordict.__version__)"

failed=0
step() {  # step NAME COMMAND...: run it, keep the log, print its tail, its rc and seconds
  local name=$1 start=$SECONDS
  shift
  echo "== $name: $*"
  "$@" >"$OUT/$name.log" 2>&1
  local rc=$?
  grep -v -i -E "warning|warn\(|^\s*$" "$OUT/$name.log" | tail -n "${TAIL:-14}"
  echo "== $name: rc=$rc, $((SECONDS - start)) s"
  [ "$rc" -eq 0 ] || failed=$((failed + 1))
}
runs=$(mktemp -d)
step sac_boots_smoke "$PY" recipes/sac_boots.py preset=smoke device="$DEVICE" \
  run_dir="$runs/sac" eval.oracle=true
step mbsac_boots_smoke "$PY" recipes/mbsac_boots.py preset=smoke device="$DEVICE" \
  run_dir="$runs/mbsac"
step mbpo_boots_smoke "$PY" recipes/mbpo_boots.py preset=smoke device="$DEVICE" \
  run_dir="$runs/mbpo"
# the recipes' compiled paths (the smoke preset turns both off): SAC loss and BOOTS rollouts
step sac_boots_smoke_compiled "$PY" recipes/sac_boots.py preset=smoke device="$DEVICE" \
  run_dir="$runs/sac_compiled" sac.compile=true eval.planner.compile=true
if [ -n "${QUICK:-}" ]; then
  step planner "$PY" bench/planner.py --quick --compile --keep-elites 50 --device "$DEVICE"
  step sac_update "$PY" bench/sac_throughput.py --device "$DEVICE" --updates 10 --rounds 1
else
  step planner "$PY" bench/planner.py --compile --keep-elites 50 --device "$DEVICE"
  step sac_update "$PY" bench/sac_throughput.py --device "$DEVICE" --compile --updates 200 \
    --rounds 3
fi
echo "gpu_check: $failed step(s) failed; logs in $OUT"
exit "$failed"
