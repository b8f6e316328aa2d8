#!/usr/bin/env bash
# The exact shield and the CBF-QP on the presets and the example scenarios, 2,000 episodes each:
# the table of docs/RESULTS.md, "Every task kind". Run from the repository root.
set -euo pipefail
bin=${1:-target/release/shieldsim}
for sc in case1 case2 scenarios/examples/corridor.toml scenarios/examples/obstacles.toml scenarios/examples/detour.toml scenarios/examples/general.toml scenarios/examples/warehouse.toml; do
  for policy in random goal; do
    for shield in exact cbf-qp; do
      "$bin" rollout --scenario "$sc" --episodes 2000 --policy "$policy" --shield "$shield" --threads 2 --seed 0 --json |
        python3 -c "import json,sys; d=json.load(sys.stdin); print('|', d['scenario'], '|', '$policy', '|', '$shield', '|', f\"{d['satisfaction_rate']*100:.2f} %\", '|', d['violations'], '|', d['infeasible_steps'], '|', f\"{d['intervention_rate']:.3f}\", '|', d['max_lateness_steps'], '|', d['guarantee'], '|')"
    done
  done
done
