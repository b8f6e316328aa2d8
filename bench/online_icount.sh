#!/usr/bin/env bash
# Instructions per sample of the online monitor (docs/DESIGN.md §6): callgrind of the
# `online_count` example at A and B samples, the difference of the totals over B - A.
#   cargo build --release -p stl --example online_count
#   bench/online_icount.sh target/release/examples/online_count ["FORMULA"] [A B]
set -euo pipefail
bin=$1; formula=${2:-"G[0,210] F[0,90] (x <= 1 | y >= 2)"}; a=${3:-100000}; b=${4:-300000}
count() {
  valgrind --tool=callgrind --callgrind-out-file=/tmp/ocg.$$.out "$bin" "$1" "$formula" > /dev/null 2>&1
  grep -E "^summary:|^totals:" /tmp/ocg.$$.out | head -1 | awk '{print $2}'
}
ia=$(count "$a"); ib=$(count "$b")
python3 -c "print(f'{($ib - $ia) / ($b - $a):.1f} instructions per sample ($formula)')"
rm -f /tmp/ocg.$$.*
