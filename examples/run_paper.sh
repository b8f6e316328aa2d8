#!/usr/bin/env bash
# Every training run of docs/RESULTS.md: 5 configurations x 3 seeds, 2 at a time (one per core).
# Resumable: rerun the same command after an interruption and each run continues from its
# last checkpoint (finished runs are skipped).
#   ./examples/run_paper.sh [STEPS] [JOBS]        (defaults: 150000 steps per run, 2 jobs)
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS="${1:-150000}"
JOBS="${2:-2}"
PY="${PYTHON:-.venv/bin/python}"
# Seed-major order: if time runs out, every configuration has the same number of seeds.
for seed in 0 1 2; do
  for config in "case1 none" "case1 exact" "case2 exact" "case1 cbf-qp" "case2 cbf-qp"; do
    echo "$config $seed"
  done
done | xargs -P "$JOBS" -L 1 bash -c '
  exec "$0" examples/train_sac.py --scenario "$1" --shield "$2" --seeds "$3" \
    --total-steps '"$STEPS"' --num-envs 8 --checkpoint-every 15000 --out results \
    2>> "results/log-$1-$2-s$3.txt"' "$PY"
