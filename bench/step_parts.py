#!/usr/bin/env python3
"""Where an env-step's instructions go, part by part (docs/BENCHMARKS.md, "Where case 1's step goes").

Runs the same two one-thread rollouts as bench/icount.sh (A and B episodes) under
`valgrind --tool=callgrind --dump-instr=yes`, attributes every instruction's own count to a part
of the step through its inline chain (`addr2line -i`: with the whole-program build nearly all of
the step is inlined into `Env::step`, so function-level profiles say little), and prints the
difference of the two runs per part divided by the steps between them, so that start-up cancels
as it does in icount.sh. The parts' sum is icount.sh's figure.

    bench/step_parts.py target/release/shieldsim case1 exact random
    bench/step_parts.py target/release/shieldsim case1 exact random --lines "shield: common"

`--lines PART` also lists that part's instructions by source line (the innermost line of this
repository in the inline chain). Needs valgrind and binutils' addr2line; build the binary plain
(`cargo build --release -p sim --bin shieldsim`: the release profile keeps line tables).
"""

import argparse
import collections
import json
import os
import re
import subprocess
import sys
import tempfile

# An instruction belongs to the first part below that a frame of its inline chain names, by
# its function (a pattern) or its file (a path fragment). `Env::step` is the root of nearly
# everything, so the environment comes after the shield's and the monitor's files: a frame
# whose inline chain the compiler lost is still placed by its source file. Out-of-line
# functions are matched by their own names.
PARTS = [
    ("random draws (policy and disturbance)", r"in_disc|rand_pcg|rand::|Pcg64|random", None),
    ("judging (STL monitor)", r"^stl::|Env::finish", None),
    ("resets and re-plans (search)", r"search::|best_plan|Env::reset|Shield::reset|rebuild", None),
    ("shield: chain", r"chain_at|sup_inf", None),
    ("shield: projection", r"project_two|tame|shorten", None),
    ("shield: common step, the rest", r"lean_step|lean_engaged|lean_reach", None),
    ("shield: general path", r"register|choose_alternative|general_step|^exact|count_visit", None),
    ("shield: filter_into and its report", r"filter_into|write_report|check_count", None),
    ("judging (STL monitor)", None, "crates/stl/"),
    ("shield: other", None, "crates/shield/"),
    ("rollout loop and policy", r"rollout::|policy::|Policy", "crates/sim/src/rollout.rs"),
    ("rollout loop and policy", None, "crates/sim/src/policy.rs"),
    ("env: targets, memberships, reward, statistics", r"Env::step", "crates/sim/"),
]


def offset(token, previous):
    """A callgrind position: absolute, `+n`/`-n` relative to the previous one, or `*` (same)."""
    if token == "*":
        return previous
    if token[0] == "+":
        return previous + int(token[1:], 0)
    if token[0] == "-":
        return previous - int(token[1:], 0)
    return int(token, 0)


def own_costs(path, binary):
    """Per-address own instruction counts of `binary`, and the total of everything else."""
    costs = collections.Counter()
    outside = 0
    objects, obj = {}, None
    addr, line, call_cost_next = 0, 0, False
    name = os.path.basename(binary)
    with open(path) as f:
        for raw in f:
            raw = raw.rstrip("\n")
            if not raw:
                continue
            m = re.match(r"^(ob|cob)=\((\d+)\)(?: (.*))?", raw)
            if m:
                if m.group(3):
                    objects[m.group(2)] = m.group(3)
                if m.group(1) == "ob":
                    obj = objects[m.group(2)]
                continue
            if raw.startswith("calls="):
                call_cost_next = True  # the next line is a call's inclusive cost
                continue
            if raw[0].isdigit() or raw[0] in "+-*":
                fields = raw.split()
                addr = offset(fields[0], addr)
                if len(fields) > 1:
                    line = offset(fields[1], line)
                if call_cost_next:
                    call_cost_next = False
                    continue
                if len(fields) > 2:
                    if obj and os.path.basename(obj) == name:
                        costs[addr] += int(fields[2])
                    else:
                        outside += int(fields[2])
    return costs, outside


def inline_chains(binary, addrs):
    """Each address's inline chain: (function, file:line) pairs, innermost first."""
    query = "\n".join(hex(a) for a in addrs) + "\n"
    out = subprocess.run(
        ["addr2line", "-a", "-i", "-f", "-C", "-e", binary],
        input=query, capture_output=True, text=True, check=True,
    ).stdout.split("\n")
    chains, cur, i = {}, None, 0
    while i < len(out):
        s = out[i]
        if s.startswith("0x"):
            cur = int(s, 16)
            chains[cur] = []
            i += 1
        elif cur is not None and i + 1 < len(out):
            chains[cur].append((s, out[i + 1].split(" (")[0]))
            i += 2
        else:
            i += 1
    return chains


def part_of(chain):
    for part, pattern, where in PARTS:
        for fn, loc in chain:
            if (pattern and re.search(pattern, fn)) or (where and where in loc):
                return part
    return "other: " + (chain[-1][0][:60] if chain else "?")


def source_line(chain, root):
    for _, loc in chain:
        if loc.startswith(root):
            return loc[len(root):]
    return chain[0][1] if chain else "?"


def run(args, episodes, out):
    cmd = [
        "valgrind", "--tool=callgrind", "--dump-instr=yes", f"--callgrind-out-file={out}",
        args.binary, "rollout", "--scenario", args.scenario, "--episodes", str(episodes),
        "--policy", args.policy, "--shield", args.shield, "--threads", "1", "--json",
    ]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"rollout failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout)["steps"]


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("binary")
    p.add_argument("scenario")
    p.add_argument("shield")
    p.add_argument("policy")
    p.add_argument("--episodes", type=int, nargs=2, default=[100, 400], metavar=("A", "B"))
    p.add_argument("--lines", metavar="PART", help="also list this part (a prefix) by source line")
    args = p.parse_args()
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__))) + "/"
    with tempfile.TemporaryDirectory() as tmp:
        runs = []
        for n in args.episodes:
            out = os.path.join(tmp, f"cg.{n}")
            runs.append((run(args, n, out), *own_costs(out, args.binary)))
    steps = runs[1][0] - runs[0][0]
    addrs = sorted(set(runs[0][1]) | set(runs[1][1]))
    chains = inline_chains(args.binary, addrs)
    diff = {a: runs[1][1][a] - runs[0][1][a] for a in addrs}
    parts, lines = collections.Counter(), collections.Counter()
    for a, c in diff.items():
        part = part_of(chains.get(a, []))
        parts[part] += c
        if args.lines and part.startswith(args.lines):
            lines[source_line(chains.get(a, []), root)] += c
    parts["outside the binary (libc, the loader)"] = runs[1][2] - runs[0][2]
    total = sum(parts.values())
    print(f"{total / steps:.0f} instructions per env-step ({args.scenario}, {args.shield}, "
          f"{args.policy}; {steps} steps between the two runs)")
    for part, c in parts.most_common():
        if abs(c) / steps >= 0.5:
            print(f"{c / steps:8.1f}  {part}")
    if args.lines:
        print(f"\n{args.lines}, by source line:")
        for loc, c in lines.most_common(40):
            if abs(c) / steps >= 0.5:
                print(f"{c / steps:8.1f}  {loc}")


if __name__ == "__main__":
    main()
