#!/usr/bin/env bash
# Instructions per env-step (docs/DESIGN.md §6: the measure that does not drift with the host):
# callgrind of two rollouts of one thread, A and B episodes, the difference of their
# instruction totals divided by the steps between them, so that start-up cancels.
# Build with a plain `cargo build --release -p sim --bin shieldsim` (not the test script's
# profile, which keeps debug assertions on). Needs valgrind.
#   bench/icount.sh target/release/shieldsim case1 exact random        # 100 vs 400 episodes
#   bench/icount.sh target/release/shieldsim FILE.toml exact random 200 500
set -euo pipefail
bin=$1; sc=$2; shield=$3; policy=$4; a=${5:-100}; b=${6:-400}
count() {
  valgrind --tool=callgrind --callgrind-out-file=/tmp/cg.$$.out "$bin" rollout --scenario "$sc" \
    --episodes "$1" --policy "$policy" --shield "$shield" --threads 1 --json > /tmp/cg.$$.json 2>/tmp/cg.$$.err
  grep -E "^summary:|^totals:" /tmp/cg.$$.out | head -1 | awk '{print $2}'
}
ia=$(count "$a"); sa=$(python3 -c "import json; print(json.load(open('/tmp/cg.$$.json'))['steps'])")
ib=$(count "$b"); sb=$(python3 -c "import json; print(json.load(open('/tmp/cg.$$.json'))['steps'])")
python3 -c "print(f'{($ib - $ia) / ($sb - $sa):.0f} instructions per env-step ($sc, $shield, $policy; {$sb - $sa} steps between the two runs)')"
rm -f /tmp/cg.$$.*
