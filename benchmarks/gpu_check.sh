#!/usr/bin/env bash
# benchmarks/gpu_check.py on a bare GPU machine (the device tool's), in under 8 minutes.
#
#   bash benchmarks/gpu_check.sh prepare     # here: the wheels the GPU image lacks, into .gpu_wheels/
#   bash benchmarks/gpu_check.sh run [ARGS]  # there, with .gpu_wheels carried: install them, then measure
#
# The GPU image holds Python 3.12 with PyTorch, numpy, scipy, matplotlib, pillow, pyyaml, tensorboard and
# tqdm, and reaches no package index; it lacks MuJoCo, dm_control, labmaze and gymnasium. dm_control's
# wheel (56 MB) goes without its locomotion and suite assets, which the forager tasks never load (they use
# dm_control.mjcf), so that the tree and the wheels fit the device tool's 64 MiB. ARGS go to gpu_check.py.
set -euo pipefail
cd "$(dirname "$0")/.."
WHEELS=.gpu_wheels
case "${1:-run}" in
  prepare)
    rm -rf "$WHEELS" && mkdir -p "$WHEELS"
    pip download -q --no-deps --only-binary=:all: --python-version "${GPU_PYTHON:-3.12}" -d "$WHEELS" \
      --platform manylinux_2_28_x86_64 --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 \
      mujoco==4.1.0 mujoco-core==4.1.0 mujoco-studio==4.1.0 mujoco-studio-wasm==4.1.0 dm-control==1.0.53 \
      dm-env dm-tree labmaze lxml pyopengl glfw gymnasium==1.4.0 farama-notifications cloudpickle wrapt absl-py
    zip -q -d "$WHEELS"/dm_control-*.whl 'dm_control/locomotion/*' 'dm_control/suite/*'
    du -sh "$WHEELS" ;;
  run)
    python3 -m venv --system-site-packages /tmp/gpu-check-venv
    . /tmp/gpu-check-venv/bin/activate
    pip install -q --no-index --no-deps "$WHEELS"/*.whl
    # The source tree itself, not installed: the package data are read from it.
    PYTHONPATH="$PWD" MUJOCO_GL=egl timeout 470 python benchmarks/gpu_check.py --out "${OUT:-/tmp}/gpu_check" "${@:2}" ;;
  *) echo "usage: bash benchmarks/gpu_check.sh prepare | run [ARGS]" >&2; exit 2 ;;
esac
