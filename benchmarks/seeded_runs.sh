#!/bin/bash
# The short seeded runs that benchmarks/compare_runs.py compares across a refactor: the three main
# agents, debug sizes, 800 env steps on HarvestLog-v0, one thread.
#   bash benchmarks/seeded_runs.sh CHECKOUT OUT     # then: compare_runs.py OUT_BEFORE/cpp OUT_AFTER/cpp
set -euo pipefail
src=$(cd "$1" && pwd); out=$(mkdir -p "$2" && cd "$2" && pwd)
py=${PYTHON:-python}
for agent in dreamerv3 ls_imagine cpp; do
  (cd "$src" && PYTHONPATH="$src" MUJOCO_GL=egl "$py" -m cpp_mujoco.cli train --preset debug --agent "$agent" \
    --task HarvestLog-v0 --steps 800 --prefill 200 --eval-every 800 --eval-episodes 2 --checkpoint-every 400 \
    --log-every 100 --video-every 0 --num-envs 2 --seed 3 --threads 1 --no-progress --logdir "$out/$agent" \
    > "$out/$agent.log" 2>&1)
done
