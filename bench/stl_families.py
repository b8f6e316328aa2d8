"""Offline robustness per operator family: `pyshield` (`Formula.robustness(truncate=True)`
through Python) against RTAMT's offline discrete-time monitor, in one process, at N = 1e5
(docs/BENCHMARKS.md, "Operator families").

Each family's formula is written in our syntax and in RTAMT's, through the identities of
crates/stl/README.md (our until and since ask the left operand at the witness too:
RTAMT is given `p until (p and q)`; iff is given as `(p implies q) and (q implies p)`).
pyshield runs best of `--rounds` calls; RTAMT once (it takes seconds to minutes). Every
sample is compared (1e-9, equal infinities equal); a family whose values differ is marked.

    .venv/bin/python bench/stl_families.py [--n 100000] [--rounds 5] [--json out.json]

RTAMT's bounded since and until are O(N * b^2) (a loop over the window inside a loop over
the window), so those families use windows of 10 samples; ours are O(N) whatever the window.

With `--peers`, mstlo-python (its incremental online monitor over the whole batch) and STLRom
(`eval_rob()` at t = 0 after the samples are added; the adding is timed apart) run the families
their languages have (bounded future operators, predicates with `abs` and products), and their
value at t = 0 is compared with ours (1e-6: STLRom interpolates linearly between samples).
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
import pyshield


def rt_iff(a: str, b: str) -> str:
    return f"((({a}) implies ({b})) and (({b}) implies ({a})))"


def rt_unless(p: str, q: str, a: int, b: int) -> str:
    return f"((always[0,{b}] ({p})) or (({p}) until[{a},{b}] (({p}) and ({q}))))"


FAMILIES: list[tuple[str, str, str | None]] = [
    (
        "predicates and connectives",
        "(x <= 1 | y >= 2) & !(x > 3) -> y < 1",
        "(((x <= 1) or (y >= 2)) and (not (x > 3))) implies (y < 1)",
    ),
    (
        "bounded future windows",
        "G[0,210] F[0,90] (x <= 1 | y >= 2)",
        "always[0,210](eventually[0,90]((x <= 1) or (y >= 2)))",
    ),
    ("bounded until", "(x <= 1) U[0,10] (y >= 2)", "(x <= 1) until[0,10] ((x <= 1) and (y >= 2))"),
    (
        "bounded past windows",
        "historically[0,210] once[0,90] (x <= 1 | y >= 2)",
        "historically[0,210](once[0,90]((x <= 1) or (y >= 2)))",
    ),
    ("bounded since", "(x <= 1) S[0,10] (y >= 2)", "(x <= 1) since[0,10] ((x <= 1) and (y >= 2))"),
    (
        "unbounded future",
        "G (x <= 3) & F (y >= 2) | (x <= 1) U (y >= 2)",
        "((always (x <= 3)) and (eventually (y >= 2))) or ((x <= 1) until ((x <= 1) and (y >= 2)))",
    ),
    (
        "unbounded past",
        "historically (x <= 3) & once (y >= 2) | (x <= 1) S (y >= 2)",
        "((historically (x <= 3)) and (once (y >= 2))) or ((x <= 1) since ((x <= 1) and (y >= 2)))",
    ),
    (
        "one-step operators",
        "prev (x >= 0) & next (y >= 0) | rise (x >= 1) | fall (y <= 0)",
        "(((prev (x >= 0)) and (next (y >= 0))) or (rise (x >= 1))) or (fall (y <= 0))",
    ),
    ("iff, xor, unless", "((x >= 0) <-> (y >= 0)) xor (x >= 1) W[0,10] (y >= 1)", None),
    (
        "nonlinear predicates",
        "sqrt(x * x + y * y) <= 2 & exp(x) / (1 + abs(y)) > 1 | pow(abs(x), 3) < y",
        "((sqrt(x*x + y*y) <= 2) and ((exp(x))/(1 + abs(y)) > 1)) or (pow(abs(x), 3) < y)",
    ),
]


# xor(iff(x >= 0, y >= 0), unless): written with the helpers, every operand bracketed.
_IFF_XY = rt_iff("x >= 0", "y >= 0")
_UNLESS = rt_unless("x >= 1", "y >= 1", 0, 10)
FAMILIES[8] = (FAMILIES[8][0], FAMILIES[8][1], f"not {rt_iff(_IFF_XY, _UNLESS)}")


# The families the peers' languages can write: (family, mstlo text or None, STLRom text or None).
PEERS = {
    "predicates and connectives": (
        "(((x <= 1) || (y >= 2)) && !(x > 3)) -> (y < 1)",
        "((x[t] <= 1 or y[t] >= 2) and not (x[t] > 3)) => (y[t] < 1)",
    ),
    "bounded future windows": (
        "G[0,210](F[0,90]((x <= 1) || (y >= 2)))",
        "alw_[0, 210] ev_[0, 90] (x[t] <= 1 or y[t] >= 2)",
    ),
    "bounded until": (
        "(x <= 1) U[0,10] (y >= 2)",
        "(x[t] <= 1) until_[0, 10] (y[t] >= 2)",
    ),
}


def peer_rows(signals: dict[str, np.ndarray], ours_at_0: dict[str, float]) -> list[dict]:
    """Times the peers on the families they can write; their value at t = 0 against ours."""
    rows = []
    x, y = signals["x"], signals["y"]
    ts = np.arange(len(x), dtype=float).tolist()
    try:
        import mstlo_python as mstlo
    except ImportError:
        mstlo = None
    try:
        import stlrom
    except ImportError:
        stlrom = None
    for name, (m_text, s_text) in PEERS.items():
        if name not in ours_at_0:
            continue
        if mstlo is not None and m_text:
            phi = mstlo.parse_formula(m_text)
            batch = {"x": list(zip(x.tolist(), ts)), "y": list(zip(y.tolist(), ts))}
            start = time.perf_counter()
            mon = mstlo.Monitor(phi, semantics="DelayedQuantitative", algorithm="Incremental")
            verdicts = mon.update_batch(batch).verdicts()
            elapsed = time.perf_counter() - start
            value = float(verdicts[0][1])
            rows.append(
                {
                    "family": name,
                    "peer": "mstlo-python",
                    "seconds": elapsed,
                    "value_at_0": value,
                    "equal": abs(value - ours_at_0[name]) <= 1e-6,
                }
            )
        if stlrom is not None and s_text:
            driver = stlrom.STLDriver()
            driver.parse_string(f"signal x, y\nphi := {s_text}\n")
            start = time.perf_counter()
            for t, a, b in zip(ts, x.tolist(), y.tolist()):
                driver.add_sample([t, a, b])
            loading = time.perf_counter() - start
            start = time.perf_counter()
            value = float(driver.get_monitor("phi").eval_rob())
            elapsed = time.perf_counter() - start
            rows.append(
                {
                    "family": name,
                    "peer": "STLRom",
                    "seconds": elapsed,
                    "loading_seconds": loading,
                    "value_at_0": value,
                    "equal": abs(value - ours_at_0[name]) <= 1e-6,
                }
            )
    return rows


def same(a: np.ndarray, b: np.ndarray) -> bool:
    if a.shape != b.shape:
        return False
    inf = np.isinf(a) | np.isinf(b)
    return bool(np.all(a[inf] == b[inf]) and np.all(np.abs(a[~inf] - b[~inf]) <= 1e-9))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--only", help="run the families whose name contains this text")
    ap.add_argument("--json")
    ap.add_argument("--peers", action="store_true", help="also mstlo-python and STLRom")
    args = ap.parse_args()
    import rtamt

    rng = np.random.default_rng(0)
    signals = {"x": np.round(rng.normal(size=args.n), 2), "y": np.round(rng.normal(size=args.n), 2)}
    data = {"time": list(range(args.n)), "x": signals["x"].tolist(), "y": signals["y"].tolist()}
    rows = []
    at_0: dict[str, float] = {}
    for name, ours_text, rt_text in FAMILIES:
        if args.only and args.only not in name:
            continue
        formula = pyshield.parse(ours_text)
        ours = formula.robustness(signals, truncate=True)
        at_0[name] = float(ours[0])
        best = first = float("inf")
        for _ in range(args.rounds):
            start = time.perf_counter()
            formula.robustness(signals, truncate=True)
            best = min(best, time.perf_counter() - start)
            start = time.perf_counter()
            formula.robustness_at(signals, 0, truncate=True)
            first = min(first, time.perf_counter() - start)
        spec = rtamt.StlDiscreteTimeOfflineSpecification()
        spec.declare_var("x", "float")
        spec.declare_var("y", "float")
        spec.spec = rt_text
        spec.parse()
        start = time.perf_counter()
        out = spec.evaluate(data)
        rtamt_s = time.perf_counter() - start
        theirs = np.array([v for _, v in out], dtype=float)
        row = {
            "family": name,
            "formula": ours_text,
            "pyshield_ms": best * 1e3,
            "pyshield_at_0_ms": first * 1e3,
            "rtamt_s": rtamt_s,
            "ratio": rtamt_s / best,
            "equal": same(np.asarray(ours), theirs),
        }
        rows.append(row)
        print(
            f"{name:28s} pyshield {best * 1e3:8.3f} ms  RTAMT {rtamt_s:8.2f} s  "
            f"{rtamt_s / best:9.0f}x  values {'equal' if row['equal'] else 'DIFFER'}",
            flush=True,
        )
    if args.peers:
        peers = peer_rows(signals, at_0)
        ours_ms = {r["family"]: r["pyshield_ms"] for r in rows}
        ours_0 = {r["family"]: r["pyshield_at_0_ms"] for r in rows}
        for r in peers:
            load = r.get("loading_seconds")
            extra = f" (+ {load:.2f} s adding the samples)" if load is not None else ""
            print(
                f"{r['family']:28s} {r['peer']:13s} {r['seconds'] * 1e3:10.3f} ms{extra}  "
                f"{r['seconds'] * 1e3 / ours_ms[r['family']]:7.1f}x pyshield's whole signal, "
                f"{r['seconds'] * 1e3 / ours_0[r['family']]:7.1f}x its value at 0  "
                f"value at 0 {'equal' if r['equal'] else 'DIFFERS'} ({r['value_at_0']:.6g})",
                flush=True,
            )
        rows += peers
    print(
        f"\nN = {args.n}; {platform.machine()}, Python {platform.python_version()}, "
        f"RTAMT {getattr(rtamt, '__version__', '0.4.10')}"
    )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
