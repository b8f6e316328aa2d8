#!/usr/bin/env python3
"""Offline STL robustness: shieldsim against RTAMT, mstlo-python and pybanquo.

Install (once; everything goes into a throw-away venv):

    python3 -m venv /tmp/peers
    /tmp/peers/bin/pip install -r tests/python/requirements.txt   # rtamt, numpy (, pytest)
    /tmp/peers/bin/pip install mstlo-python pybanquo              # optional peers
    cargo build --release -p sim                                  # target/release/shieldsim

Run (from the repo root):

    /tmp/peers/bin/python bench/stl_vs_peers.py                   # N = 1e3, 1e4, 1e5, 1e6
    /tmp/peers/bin/python bench/stl_vs_peers.py --max-n 100000 --json /tmp/bench.json

Trace: `d = numpy.random.default_rng(20240601).standard_normal(2N)`, x = d[:N], y = d[N:]
(so y, and the value at t=0, change with N), one sample per time step.

Formulas (our syntax):
  (a) G[0,210] F[0,90] (x <= 1 | y >= 2)
  (b) F[0,60] G[0,10] (x >= 0) & F[150,180] G[0,10] (y >= 0) & G[0,190] F[0,110] (x - y <= 0.5)
  (c) (x >= 0) U[0,50] (y >= 0)

What is timed, per tool (input conversion is done beforehand and NOT timed):
  * shieldsim: the whole CLI process, `robustness F --trace FILE.csv --truncate` (prints all N
    values) and with `--at 0`; both include process start, CSV parsing and output. The row
    `floor: x >= 0` is the same CLI on a trivial formula, i.e. roughly the start+parse+print
    cost to subtract. The authoritative number for our monitor itself is the criterion bench
    `cargo bench -p stl --bench robustness` (same formulas and N, its own deterministic trace).
  * RTAMT (StlDiscreteTimeOfflineSpecification): `spec.evaluate(...)` only (parse excluded).
    Its `until` leaves p out at the witness, so (c) is given to it as
    `(x>=0) until[0,50] ((x>=0) and (y>=0))`, equal to our (paper) until.
  * mstlo-python (an online monitor, DelayedQuantitative, Incremental): `Monitor(...)` +
    `update_batch(...)` + `verdicts()` over the whole trace. Its predicates compare one
    signal with a constant, so (b) uses a derived input signal w = x - y (computed before
    timing) and `w <= 0.5`. Its until already is the paper one (checked: all 950 verdicts of
    (c) at N=1e3 equal RTAMT's rewritten until).
  * pybanquo 0.1.1: `formula.evaluate(trace)` (Trace construction excluded). It has no bounded
    until, so (c) is encoded exactly as OR_{k=0..50} (X^k (y >= 0) & G[0,k] (x >= 0)) with its
    Next operator: a costly encoding, not banquo's fault; labelled `banquo (c unrolled)`.

A run whose predicted time (from the previous N, with the measured scaling exponent, at least
linear) exceeds --budget seconds is skipped and reported as `skipped`, with the extrapolated
time; RTAMT and shieldsim always run up to N = 1e5. Fast runs are repeated and the best time
is kept.

The script checks that every tool's value at t=0 agrees, per formula and N, and at N = 1000
with the reference values below; it exits 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SEED = 20240601

FORMULAS = {
    "a": "G[0,210] F[0,90] (x <= 1 | y >= 2)",
    "b": "F[0,60] G[0,10] (x >= 0) & F[150,180] G[0,10] (y >= 0) & G[0,190] F[0,110] (x - y <= 0.5)",
    "c": "(x >= 0) U[0,50] (y >= 0)",
}
EXPECTED_T0_N1000 = {"a": 2.9109162750011652, "b": -0.7744169085039386, "c": 0.4693207943802901}

RTAMT_TEXT = {
    "a": "always[0,210](eventually[0,90]((x <= 1) or (y >= 2)))",
    "b": "(eventually[0,60](always[0,10](x >= 0))) and (eventually[150,180](always[0,10](y >= 0)))"
    " and (always[0,190](eventually[0,110]((x - y) <= 0.5)))",
    # paper until == RTAMT `p until (p and q)`
    "c": "(x >= 0) until[0,50] ((x >= 0) and (y >= 0))",
}
MSTLO_TEXT = {
    "a": "G[0,210](F[0,90]((x <= 1) || (y >= 2)))",
    "b": "F[0,60](G[0,10](x >= 0)) && F[150,180](G[0,10](y >= 0)) && G[0,190](F[0,110](w <= 0.5))",
    "c": "(x >= 0) U[0,50] (y >= 0)",
}
BANQUO_TEXT = {
    "a": "always{0.0,210.0} (eventually{0.0,90.0} (x <= 1.0 or -1.0 * y <= -2.0))",
    "b": "eventually{0.0,60.0} (always{0.0,10.0} (-1.0 * x <= 0.0))"
    " and eventually{150.0,180.0} (always{0.0,10.0} (-1.0 * y <= 0.0))"
    " and always{0.0,190.0} (eventually{0.0,110.0} (x - y <= 0.5))",
}


def make_trace(n: int) -> tuple[np.ndarray, np.ndarray]:
    d = np.random.default_rng(SEED).standard_normal(2 * n)
    return d[:n], d[n:]


# ------------------------------------------------------------------------------------------
# Tools. Each `prepare(key, x, y, workdir)` does the untimed set-up and returns a zero-argument
# callable that runs the monitor and returns the robustness at t = 0.
# ------------------------------------------------------------------------------------------

Runner = Callable[[], float]


def fmt_n(n: int) -> str:
    e = round(math.log10(n))
    return f"1e{e}" if 10**e == n else str(n)


def find_shieldsim() -> tuple[Path | None, str]:
    env = os.environ.get("SHIELDSIM")
    if env:
        return (Path(env), "$SHIELDSIM") if Path(env).is_file() else (None, f"$SHIELDSIM={env}")
    for profile in ("release", "debug"):
        p = REPO / "target" / profile / "shieldsim"
        if p.is_file():
            return p, profile
    return None, "target/{release,debug}/shieldsim missing"


_csv_cache: dict[int, Path] = {}


def trace_csv(n: int, x: np.ndarray, y: np.ndarray, workdir: Path) -> Path:
    if n not in _csv_cache:
        path = workdir / f"trace_{n}.csv"
        with path.open("w") as f:
            f.write("x,y\n")
            # float.__repr__: shortest round-trip text, so the CLI sees the exact doubles
            f.writelines(f"{a!r},{b!r}\n" for a, b in zip(x.tolist(), y.tolist()))
        _csv_cache[n] = path
    return _csv_cache[n]


def shieldsim_tool(binary: Path, at0: bool, formula_override: str | None = None):
    def prepare(key: str, x: np.ndarray, y: np.ndarray, workdir: Path) -> Runner:
        csv = trace_csv(len(x), x, y, workdir)
        text = formula_override or FORMULAS[key]
        cmd = [str(binary), "robustness", text, "--trace", str(csv), "--truncate"]
        if at0:
            cmd += ["--at", "0"]

        def run() -> float:
            res = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
            if res.returncode != 0:
                raise RuntimeError(f"shieldsim exited {res.returncode}: {res.stderr.decode()}")
            first = res.stdout.split(b"\n", 1)[0]
            return float(first)

        return run

    return prepare


def rtamt_prepare(key: str, x: np.ndarray, y: np.ndarray, workdir: Path) -> Runner:
    import rtamt

    n = len(x)
    xl, yl, tl = x.tolist(), y.tolist(), list(range(n))

    def run() -> float:
        spec = rtamt.StlDiscreteTimeOfflineSpecification()
        spec.declare_var("x", "float")
        spec.declare_var("y", "float")
        spec.spec = RTAMT_TEXT[key]
        spec.parse()
        data = {"time": tl, "x": list(xl), "y": list(yl)}
        t0 = time.perf_counter()
        out = spec.evaluate(data)
        run.elapsed = time.perf_counter() - t0  # type: ignore[attr-defined]
        assert out[0][0] == 0
        return float(out[0][1])

    run.self_timed = True  # type: ignore[attr-defined]
    return run


def mstlo_prepare(key: str, x: np.ndarray, y: np.ndarray, workdir: Path) -> Runner:
    import mstlo_python as mstlo

    phi = mstlo.parse_formula(MSTLO_TEXT[key])
    ts = np.arange(len(x), dtype=float).tolist()
    batch = {"x": list(zip(x.tolist(), ts)), "y": list(zip(y.tolist(), ts))}
    if key == "b":
        batch["w"] = list(zip((x - y).tolist(), ts))

    def run() -> float:
        mon = mstlo.Monitor(phi, semantics="DelayedQuantitative", algorithm="Incremental")
        verdicts = mon.update_batch(batch).verdicts()
        ts0, v0 = verdicts[0]
        assert ts0 == 0.0, ts0
        return float(v0)

    return run


def _banquo_until_unrolled(bq, ops, b: int):
    p = bq.Predicate({"x": -1.0}, 0.0)  # -x <= 0  i.e.  x >= 0
    q = bq.Predicate({"y": -1.0}, 0.0)  # y >= 0

    def shifted(f, k):
        for _ in range(k):
            f = ops.Next(f)
        return f

    out = None
    for k in range(b + 1):
        term = ops.And(shifted(q, k), ops.Always.with_bounds((0.0, float(k)), p))
        out = term if out is None else ops.Or(out, term)
    return out


def banquo_prepare(key: str, x: np.ndarray, y: np.ndarray, workdir: Path) -> Runner:
    import banquo as bq
    import banquo.operators as ops
    import banquo.stl as bstl

    formula = _banquo_until_unrolled(bq, ops, 50) if key == "c" else bstl.parse(BANQUO_TEXT[key])
    trace = bq.Trace({float(t): {"x": a, "y": b} for t, (a, b) in enumerate(zip(x.tolist(), y.tolist()))})

    def run() -> float:
        return float(next(iter(formula.evaluate(trace).states())))

    return run


@dataclass
class Tool:
    name: str
    prepare: Callable[..., Runner]
    formulas: tuple[str, ...] = ("a", "b", "c")
    forced_max_n: int = 0  # always run up to this N, whatever the budget
    label: dict[str, str] = field(default_factory=dict)  # per-formula display name override


def available_tools() -> tuple[list[Tool], list[str]]:
    tools: list[Tool] = []
    notes: list[str] = []
    binary, how = find_shieldsim()
    if binary is None:
        notes.append(f"shieldsim: not found ({how}); build with `cargo build --release -p sim`")
    else:
        debug = "debug" in binary.resolve().parts
        tag = " [DEBUG BUILD: not representative]" if debug else ""
        notes.append(f"shieldsim: {binary} ({how})")
        tools.append(Tool(f"shieldsim CLI full{tag}", shieldsim_tool(binary, False), forced_max_n=10**5))
        tools.append(Tool(f"shieldsim CLI --at 0{tag}", shieldsim_tool(binary, True), forced_max_n=10**5))
        tools.append(
            Tool(
                f"shieldsim CLI full{tag}",
                shieldsim_tool(binary, False, formula_override="x >= 0"),
                formulas=("floor",),
                forced_max_n=10**5,
            )
        )
    try:
        with warnings.catch_warnings():
            # antlr4 4.7 / RTAMT's generated parsers import typing.io (deprecated in 3.11)
            warnings.filterwarnings("ignore", message=r"typing\.io is deprecated", category=DeprecationWarning)
            import rtamt  # noqa: F401  (availability check)

        from importlib.metadata import version

        tools.append(Tool(f"RTAMT {version('rtamt')}", rtamt_prepare, forced_max_n=10**5))
    except ImportError as e:
        notes.append(f"RTAMT: not importable ({e}); pip install rtamt")
    try:
        import mstlo_python

        tools.append(
            Tool(f"mstlo-python {mstlo_python.__version__}", mstlo_prepare, label={"b": "(b, w = x-y)"})
        )
    except ImportError as e:
        notes.append(f"mstlo-python: not importable ({e}); pip install mstlo-python")
    try:
        import banquo  # noqa: F401
        from importlib.metadata import version

        tools.append(Tool(f"pybanquo {version('pybanquo')}", banquo_prepare, label={"c": "(c unrolled)"}))
    except ImportError as e:
        notes.append(f"pybanquo: not importable ({e}); pip install pybanquo")
    return tools, notes


# ------------------------------------------------------------------------------------------
# Timing
# ------------------------------------------------------------------------------------------


def time_runner(run: Runner) -> tuple[float, float, int]:
    """Best-of-k seconds, the value, and k: repeat fast runs, run slow ones once."""

    def once() -> tuple[float, float]:
        t0 = time.perf_counter()
        v = run()
        dt = time.perf_counter() - t0
        return getattr(run, "elapsed", dt) if getattr(run, "self_timed", False) else dt, v

    best, value = once()
    reps = 5 if best < 0.2 else 3 if best < 2.0 else 1
    for _ in range(reps - 1):
        dt, v = once()
        if v != value and not (math.isnan(v) and math.isnan(value)):
            raise RuntimeError(f"non-deterministic value {v} != {value}")
        best = min(best, dt)
    return best, value, reps


@dataclass
class Row:
    tool: str
    key: str
    formula: str
    n: int
    seconds: float | None
    value: float | None
    reps: int = 0
    note: str = ""


def predict(history: list[tuple[int, float]], n: int) -> float | None:
    if not history:
        return None
    n1, t1 = history[-1]
    exp = 1.0
    if len(history) >= 2:
        n0, t0 = history[-2]
        if t0 > 0 and t1 > 0:
            exp = max(1.0, math.log(t1 / t0) / math.log(n1 / n0))
    return t1 * (n / n1) ** exp


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--max-n", type=int, default=10**6)
    ap.add_argument("--budget", type=float, default=60.0, help="max predicted seconds of one run")
    ap.add_argument("--json", type=Path, help="also write the rows here")
    args = ap.parse_args()

    ns = [n for n in (10**3, 10**4, 10**5, 10**6) if n <= args.max_n]
    tools, notes = available_tools()
    rows: list[Row] = []
    history: dict[tuple[str, str], list[tuple[int, float]]] = {}
    with tempfile.TemporaryDirectory(prefix="stl_bench_") as tmp:
        workdir = Path(tmp)
        for n in ns:
            x, y = make_trace(n)
            for tool in tools:
                for key in tool.formulas:
                    fname = tool.label.get(key, key) if key != "floor" else "floor: x >= 0"
                    hist = history.setdefault((tool.name, key), [])
                    guess = predict(hist, n)
                    forced = n <= tool.forced_max_n
                    if guess is not None and guess > args.budget and not forced:
                        rows.append(Row(tool.name, key, fname, n, None, None,
                                        note=f"skipped: extrapolated ≈ {guess:.0f} s > budget {args.budget:.0f} s"))
                        print(f"  skip {tool.name} {fname} N={n} (≈{guess:.0f} s)", file=sys.stderr)
                        continue
                    run = tool.prepare(key if key != "floor" else "a", x, y, workdir)
                    secs, value, reps = time_runner(run)
                    hist.append((n, secs))
                    rows.append(Row(tool.name, key, fname, n, secs, value, reps))
                    print(f"  {tool.name:32s} {fname:14s} N={n:>8d} {secs:10.4f} s  t0={value!r}",
                          file=sys.stderr, flush=True)

    # ---- report ---------------------------------------------------------------------------
    print("| tool | formula | N | seconds | value at t=0 |")
    print("|---|---|---:|---:|---|")
    for r in rows:
        secs = f"{r.seconds:.4f}" if r.seconds is not None else "—"
        val = repr(r.value) if r.value is not None else r.note
        reps = f" (best of {r.reps})" if r.reps > 1 else ""
        print(f"| {r.tool} | {r.formula} | {fmt_n(r.n)} | {secs}{reps} | {val} |")
    print()
    for note in notes:
        print(f"- {note}")

    ok = True
    print("\nAgreement of the value at t=0:")
    for key in FORMULAS:
        for n in ns:
            vals = {r.tool: r.value for r in rows if r.n == n and r.key == key and r.value is not None}
            if not vals:
                continue
            ref = EXPECTED_T0_N1000[key] if n == 1000 else next(iter(vals.values()))
            bad = {t: v for t, v in vals.items() if not abs(v - ref) <= 1e-12}
            status = "OK" if not bad else f"MISMATCH {bad}"
            ok &= not bad
            print(f"- ({key}) N={fmt_n(n)}: {len(vals)} tools, reference {ref!r}"
                  f"{' (expected)' if n == 1000 else ''}: {status}")

    if args.json:
        args.json.write_text(json.dumps([r.__dict__ for r in rows], indent=1))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
