"""`Formula.robustness(truncate=True)` through Python on formula (a) at N = 1e5, against the
Rust monitor alone on the same arrays and against RTAMT, all in one process and one run
(docs/BENCHMARKS.md, "Through Python"). Rounds interleave the Python call and the Rust-only
timing, best of each; RTAMT runs once (it takes seconds), and its values are compared with
pyshield's on every sample.

    .venv/bin/python bench/python_stl.py [--rounds 5] [--no-rtamt]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pyshield

TEXT = "G[0,210] F[0,90] (x <= 1 | y >= 2)"
RTAMT_TEXT = "always[0,210](eventually[0,90]((x <= 1) or (y >= 2)))"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--no-rtamt", action="store_true")
    args = ap.parse_args()
    formula = pyshield.parse(TEXT)
    rng = np.random.default_rng(0)
    signals = {"x": rng.normal(size=args.n), "y": rng.normal(size=args.n)}
    ours = formula.robustness(signals, truncate=True)
    py_best = rust_best = float("inf")
    for _ in range(args.rounds):
        for _ in range(10):
            start = time.perf_counter()
            formula.robustness(signals, truncate=True)
            py_best = min(py_best, time.perf_counter() - start)
        rust_best = min(rust_best, formula._time_robustness(signals, truncate=True, repeats=10))
    print(
        f"formula (a), N = {args.n}: through Python {py_best * 1e3:.3f} ms, the Rust monitor "
        f"alone {rust_best * 1e3:.3f} ms: {py_best / rust_best:.2f}x"
    )
    if args.no_rtamt:
        return
    import rtamt

    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    spec.declare_var("x", "float")
    spec.declare_var("y", "float")
    spec.spec = RTAMT_TEXT
    spec.parse()
    data = {"time": list(range(args.n)), "x": signals["x"].tolist(), "y": signals["y"].tolist()}
    start = time.perf_counter()
    out = spec.evaluate(data)
    rtamt_s = time.perf_counter() - start
    theirs = np.array([v for _, v in out])
    worst = float(np.max(np.abs(theirs - ours))) if len(theirs) == len(ours) else float("nan")
    print(
        f"RTAMT {rtamt_s:.2f} s: pyshield through Python is {rtamt_s / py_best:.0f}x faster, "
        f"the Rust monitor {rtamt_s / rust_best:.0f}x; {len(theirs)} values, largest "
        f"difference {worst:g}"
    )


if __name__ == "__main__":
    main()
