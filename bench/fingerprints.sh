#!/usr/bin/env bash
# The 12 fingerprint rollouts: both presets x the three shield modes x the random and goal
# policies, 1000 episodes each on 2 threads, printed as one JSON line each without the timing
# keys. A change that should not alter behaviour leaves this output identical; run it with the
# binary of each side and diff:
#   bench/fingerprints.sh target/release/shieldsim [SEED] > after.txt
set -euo pipefail
bin=${1:-target/release/shieldsim}
seed=${2:-0}
for scenario in case1 case2; do
  for shield in exact cbf-qp none; do
    for policy in random goal; do
      "$bin" rollout --scenario "$scenario" --episodes 1000 --policy "$policy" \
        --shield "$shield" --threads 2 --seed "$seed" --json |
        python3 -c 'import json, sys
d = json.load(sys.stdin)
for k in ("steps_per_second", "wall_seconds"):
    d.pop(k, None)
print(json.dumps(d, sort_keys=True))'
    done
  done
done
