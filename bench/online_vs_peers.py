#!/usr/bin/env python3
"""The online monitor on formula (a), `G[0,210] F[0,90] (x <= 1 | y >= 2)`, against RTAMT's
online monitor and mstlo's incremental one, in one run (docs/BENCHMARKS.md, "Online
monitor"): nanoseconds per sample of

  * the Rust monitor alone (`target/release/examples/online_count`, a subprocess);
  * `pyshield.OnlineMonitor.push` from a Python loop, one sample per call;
  * RTAMT 0.4's discrete-time online monitor (`StlDiscreteTimeOnlineSpecification`, which
    needs the formula `pastify()`-ed: its output at sample `t + 300` is the value at `t`);
  * mstlo-python's `Monitor(..., algorithm="Incremental")` over the whole batch, if installed.

pyshield's verdicts are compared with RTAMT's on every sample both decide.

    cargo build --release -p stl --example online_count
    .venv/bin/python bench/online_vs_peers.py [--n 20000]
"""

from __future__ import annotations

import argparse
import re
import subprocess
import time
from pathlib import Path

import numpy as np
import pyshield

REPO = Path(__file__).resolve().parents[1]
TEXT = "G[0,210] F[0,90] (x <= 1 | y >= 2)"
RTAMT_TEXT = "always[0,210](eventually[0,90]((x <= 1) or (y >= 2)))"
MSTLO_TEXT = "G[0,210](F[0,90]((x <= 1) || (y >= 2)))"
HORIZON = 300


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=20_000)
    ap.add_argument("--example", type=Path, default=REPO / "target/release/examples/online_count")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    x, y = rng.normal(size=args.n), rng.normal(size=args.n)

    out = subprocess.run(
        [str(args.example), str(max(args.n, 1_000_000)), TEXT],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    rust_ns = float(re.search(r"([0-9.]+) ns per sample", out).group(1))  # type: ignore[union-attr]

    m = pyshield.OnlineMonitor(TEXT, ["x", "y"])
    ours: dict[int, float] = {}
    start = time.perf_counter()
    for i in range(args.n):
        for v in m.push((x[i], y[i])):
            ours[v.t] = v.robustness
    py_ns = (time.perf_counter() - start) / args.n * 1e9

    import rtamt

    spec = rtamt.StlDiscreteTimeOnlineSpecification()
    spec.declare_var("x", "float")
    spec.declare_var("y", "float")
    spec.spec = RTAMT_TEXT
    spec.parse()
    spec.pastify()
    theirs: dict[int, float] = {}
    xl, yl = x.tolist(), y.tolist()
    start = time.perf_counter()
    for i in range(args.n):
        theirs[i - HORIZON] = spec.update(i, [("x", xl[i]), ("y", yl[i])])
    rtamt_ns = (time.perf_counter() - start) / args.n * 1e9
    common = [t for t in ours if t in theirs and t >= 0]
    worst = max(abs(ours[t] - theirs[t]) for t in common) if common else float("nan")

    line = (
        f"N = {args.n}: Rust alone {rust_ns:.0f} ns/sample, pyshield.OnlineMonitor from Python "
        f"{py_ns:.0f} ns, RTAMT online {rtamt_ns:.0f} ns ({rtamt_ns / rust_ns:.0f}x Rust, "
        f"{rtamt_ns / py_ns:.0f}x Python); {len(common)} verdicts compared with RTAMT, largest "
        f"difference {worst:g}"
    )
    try:
        import mstlo_python as mstlo

        ts = np.arange(args.n, dtype=float).tolist()
        batch = {"x": list(zip(xl, ts)), "y": list(zip(yl, ts))}
        phi = mstlo.parse_formula(MSTLO_TEXT)
        mon = mstlo.Monitor(phi, semantics="DelayedQuantitative", algorithm="Incremental")
        start = time.perf_counter()
        mon.update_batch(batch).verdicts()
        mstlo_ns = (time.perf_counter() - start) / args.n * 1e9
        line += f"; mstlo incremental {mstlo_ns:.0f} ns ({mstlo_ns / rust_ns:.1f}x Rust)"
    except ImportError:
        line += "; mstlo-python not installed"
    print(line)


if __name__ == "__main__":
    main()
