#!/usr/bin/env bash
# Every training run of docs/RESULTS.md: 5 configurations x 3 seeds, 2 at a time (one per core).
# Case 1 under a shield learns more slowly (the agent must leave the goal before every
# charging deadline), so its runs are longer. Resumable: rerun the same command after an
# interruption and each run continues from its last checkpoint (finished runs are skipped; a
# larger step count extends a finished run).
#   ./examples/run_paper.sh [JOBS]        (default: 2 jobs)
set -euo pipefail
cd "$(dirname "$0")/.."
JOBS="${1:-2}"
PY="${PYTHON:-.venv/bin/python}"
mkdir -p results
# Seed-major order: if time runs out, every configuration has the same number of seeds.
for seed in 0 1 2; do
  echo "case1 none $seed 150000"
  echo "case1 exact $seed 250000"
  echo "case2 exact $seed 150000"
  echo "case1 cbf-qp $seed 250000"
  echo "case2 cbf-qp $seed 150000"
done | xargs -P "$JOBS" -L 1 bash -c '
  exec "$0" examples/train_sac.py --scenario "$1" --shield "$2" --seeds "$3" \
    --total-steps "$4" --num-envs 8 --checkpoint-every 15000 --out results \
    2>> "results/log-$1-$2-s$3.txt"' "$PY"
