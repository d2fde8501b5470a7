#!/usr/bin/env bash
# Download, on a machine with the package registries, the wheels that bench/gpu_check.sh
# installs on a GPU machine without them (Python 3.12, x86-64; its image has torch, numpy,
# matplotlib, tensorboard, tqdm, pyyaml, joblib, cloudpickle, packaging). Into ./.whl/
# (ignored by git); then: carry .whl to the GPU machine and run bench/gpu_check.sh there.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
mkdir -p .whl
platforms=()
for n in 2_17 2_27 2_28 2_31 2_34 2_35; do platforms+=(--platform "manylinux_${n}_x86_64"); done
platforms+=(--platform manylinux2014_x86_64 --platform manylinux1_x86_64)
fetch() {  # name==version, binary wheels for CPython 3.12
  "$PY" -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 \
    --implementation cp "${platforms[@]}" -d .whl "$1"
}
for pkg in torchrl==0.15.0 tensordict==0.15.7 hoptorch pyvers gymnasium==1.4.0 \
  farama-notifications mujoco==4.0.1 mujoco-core mujoco-studio glfw pyopengl \
  hydra-core==1.3.8 omegaconf==2.3.1 hydra-joblib-launcher; do
  fetch "$pkg"
done
# pure-Python, published as a source archive only: build its (py3-none-any) wheel here
"$PY" -m pip wheel -q --no-deps -w .whl antlr4-python3-runtime==4.9.3
ls -la .whl
du -sh .whl
