"""`pyshield.rtamt` against RTAMT itself: the discrete-time examples of RTAMT's README run with
the import changed and print the same; offline `evaluate` equals RTAMT's on random
specifications in RTAMT's spelling and meaning; online `update` after `pastify` equals RTAMT's
on every sample, warm-up included, wherever RTAMT's past-time form is the specification's."""

from __future__ import annotations

import contextlib
import io
import math
import random
import sys
from pathlib import Path

import pyshield
import pytest
import rtamt
from pyshield import rtamt as ours

sys.path.insert(0, str(Path(__file__).parent))
from test_rtamt_crosscheck import (  # noqa: E402
    EXTENDED_OPS,
    Node,
    gen_formula,
    gen_signal,
    ops_in,
    rt,
)

# RTAMT's README, "Discrete-time online monitor" (the program as printed there).
README_ONLINE = """
import sys

def monitor():
    # # stl
    spec = rtamt.StlDiscreteTimeSpecification()
    spec.declare_var('a', 'float')
    spec.declare_var('b', 'float')
    spec.spec = 'eventually[0,1] (a >= b)'

    try:
        spec.parse()
        spec.pastify()
    except rtamt.RTAMTException as err:
        print('RTAMT Exception: {}'.format(err))
        sys.exit()

    rob = spec.update(0, [('a', 100.0), ('b', 20.0)])
    print('time=' + str(0) + ' rob=' + str(rob))

    rob = spec.update(1, [('a', -1.0), ('b', 2.0)])
    print('time=' + str(0) + ' rob=' + str(rob))

    rob = spec.update(2, [('a', -2.0), ('b', -10.0)])
    print('time=' + str(0) + ' rob=' + str(rob))

monitor()
"""

# RTAMT's README, "Working with time units and timing assumptions" (time_units_1 to _8): the
# common body, with each example's unit, sampling period, specification and time stamps.
TIME_UNITS_BODY = """
def monitor():
    spec = rtamt.StlDiscreteTimeSpecification()
    spec.name = 'Bounded-response Request-Grant'
    spec.declare_var('req', 'float')
    spec.declare_var('gnt', 'float')
    spec.declare_var('out', 'float')
    {setup}
    spec.spec = {spec!r}
    try:
        spec.parse()
        spec.update({t0}, [('req', 0.1), ('gnt', 0.3)])
        spec.update({t1}, [('req', 0.45), ('gnt', 0.12)])
        spec.update({t2}, [('req', 0.78), ('gnt', 0.18)])
        nb_violations = spec.sampling_violation_counter
        print('violations', nb_violations)
    except rtamt.RTAMTException as err:
        print('RTAMT Exception: {{}}'.format(err))

monitor()
"""
BOUNDED = "out = (req>=3) implies (eventually[0:5](gnt>=3))"
TIME_UNITS = [
    ("pass", BOUNDED, (0, 1, 2)),
    ("pass", BOUNDED, (0, 1.02, 1.98)),
    ("pass", BOUNDED, (0, 1.02, 2.14)),
    ("spec.set_sampling_period(1, 's', 0.2)", BOUNDED, (0, 1.02, 2.14)),
    (
        "spec.unit = 's'; spec.set_sampling_period(500, 'ms', 0.1)",
        "out = (req>=3) implies (eventually[0.5:1.5](gnt>=3))",
        (0, 0.5, 1),
    ),
    (
        "spec.unit = 'ms'; spec.set_sampling_period(500, 'ms', 0.1)",
        "out = (req>=3) implies (eventually[500:1500](gnt>=3))",
        (0, 500, 1000),
    ),
    (
        "spec.unit = 'ms'; spec.set_sampling_period(1, 's', 0.1)",
        "out = always((req>=3) implies (eventually[500:1500](gnt>=3)))",
        (0, 1, 2),
    ),
    (
        "spec.unit = 'ms'; spec.set_sampling_period(1, 's', 0.1)",
        "out = always((req>=3) implies (eventually[500s:1500s](gnt>=3)))",
        (0, 1, 2),
    ),
]


def run_program(source: str, module: object) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(source, "<example>", "exec"), {"rtamt": module, "__name__": "__main__"})
    return out.getvalue()


def test_readme_discrete_online_example_prints_the_same() -> None:
    theirs = run_program(README_ONLINE, rtamt)
    assert theirs == "time=0 rob=80.0\ntime=0 rob=80.0\ntime=0 rob=8.0\n"
    assert run_program(README_ONLINE, ours) == theirs


@pytest.mark.parametrize("k", range(len(TIME_UNITS)), ids=lambda k: f"time_units_{k + 1}")
def test_readme_time_unit_examples_print_the_same(k: int) -> None:
    setup, spec, (t0, t1, t2) = TIME_UNITS[k]
    source = TIME_UNITS_BODY.format(setup=setup, spec=spec, t0=t0, t1=t1, t2=t2)
    theirs = run_program(source, rtamt)
    assert theirs.strip(), "the example prints something"
    assert run_program(source, ours) == theirs


def _both(text: str, signals: dict[str, list[float]]) -> tuple[list[float], list[float]]:
    data = {"time": list(range(len(next(iter(signals.values())))))}
    data.update(signals)
    values = []
    for module in (ours, rtamt):
        spec = module.StlDiscreteTimeSpecification()
        for s in signals:
            spec.declare_var(s, "float")
        spec.spec = text
        spec.parse()
        out = spec.evaluate(data)
        assert [t for t, _ in out] == data["time"]
        values.append([float(v) for _, v in out])
    return values[0], values[1]


def _same(a: float, b: float) -> bool:
    return a == b if math.isinf(a) or math.isinf(b) else abs(a - b) <= 1e-9


def test_offline_evaluate_equals_rtamt_in_its_own_meaning() -> None:
    """Random specifications in RTAMT's spelling, with RTAMT's until and since (the left
    operand not asked at the witness) and its `unless`, nested with every other operator
    but iff/xor, and nonlinear predicates: every sample equal."""
    ops = (
        [op for op in EXTENDED_OPS[0] if op not in ("<->", "xor")],
        [w for op, w in zip(*EXTENDED_OPS) if op not in ("<->", "xor")],
    )
    seen: set[str] = set()
    checked = 0
    for i in range(150):
        rng = random.Random(4242 + i)
        signals = {s: gen_signal(rng, rng.randint(30, 90)) for s in ("x", "y")}
        n = min(len(v) for v in signals.values())
        signals = {s: v[:n] for s, v in signals.items()}
        formula = gen_formula(rng, ["x", "y"], rng.randint(1, 3), 0.04, ops, nonlinear=0.3)
        text = rt(formula, rewrite_until=False)
        mine, theirs = _both(text, signals)
        bad = [t for t, (a, b) in enumerate(zip(mine, theirs)) if not _same(a, b)]
        assert not bad, f"{text}\n t={bad[0]}: pyshield.rtamt {mine[bad[0]]} RTAMT {theirs[bad[0]]}"
        seen |= ops_in(formula)
        checked += 1
    assert {"U", "S", "U*", "S*", "W", "G*", "F*", "O", "H"} <= seen
    assert checked == 150


def test_rtamt_unless_and_until_words() -> None:
    # (RTAMT 0.4.10 fails on `unless` without an interval: its parser reads the missing
    # interval; pyshield.rtamt takes it as the rest of the trace.)
    signals = {"x": [1.0, -1.0, 2.0, 0.5, -0.5, 3.0] * 5, "y": [0.0, 1.0, -2.0, 1.5, 0.5, -1.0] * 5}
    for text in [
        "(x >= 0) unless[1,3] (y >= 1)",
        "(x >= 0) until[0,2] (y >= 1)",
        "(x >= 0) since (y >= 1)",
        "x >= 0 until y >= 1",
        "out = always[0:2] (x >= 0 or y <= 1)",
    ]:
        mine, theirs = _both(text, signals)
        assert all(_same(a, b) for a, b in zip(mine, theirs)), text


def _online(module: object, text: str, xs: list[float], ys: list[float]) -> list[float]:
    spec = module.StlDiscreteTimeSpecification()  # type: ignore[attr-defined]
    spec.declare_var("x", "float")
    spec.declare_var("y", "float")
    spec.spec = text
    spec.parse()
    spec.pastify()
    return [spec.update(t, [("x", x), ("y", y)]) for t, (x, y) in enumerate(zip(xs, ys))]


# Specifications whose predicates all sit at the full depth of the future operators, where
# RTAMT's past-time form is the specification's own: there the online values agree on every
# sample, the first `horizon` (warm-up) ones included.
ONLINE_SPECS = [
    "eventually[0,3](always[0,2]((x >= y) or (y <= 0.5)))",
    "always[1,4](x >= 0.2)",
    "once[0,2](eventually[0,3](x >= 0))",
    "historically[1,3](always[0,2](x >= y))",
    "eventually[2,2](not (x <= 0))",
    "prev (eventually[0,3](x >= 0))",
    "always[0,2](eventually[1,3](x >= 0.1) and eventually[1,3](y >= 0.1))",
    "(x >= 0) since[1,5] (y >= 0.5)",
    "historically (x <= 2)",
    "once[2,6](x*y >= 0.2)",
]


def test_online_update_equals_rtamt_on_every_sample() -> None:
    rng = random.Random(7)
    xs = [round(rng.gauss(0, 1), 1) for _ in range(60)]
    ys = [round(rng.gauss(0, 1), 1) for _ in range(60)]
    for text in ONLINE_SPECS:
        assert _online(ours, text, xs, ys) == _online(rtamt, text, xs, ys), text


# With until (RTAMT's "precedes" online), the values agree from sample `horizon` on; before it
# RTAMT takes the left operand as true before the first sample, and ours as absent.
ONLINE_UNTIL_SPECS = [
    ("(x >= 0) until[1,4] (y >= 0.5)", 4),
    ("(x >= 0) until[0,3] (y >= 0.5)", 3),
    ("(x >= 0) until[0,0] (y >= 0.5)", 0),
    ("eventually[0,2]((x >= 0) until[1,3] (y >= 0))", 5),
    ("(x >= 0) unless[1,3] (y >= 0.5)", 3),
]


def test_online_until_equals_rtamt_after_the_warm_up() -> None:
    rng = random.Random(11)
    xs = [round(rng.gauss(0, 1), 1) for _ in range(80)]
    ys = [round(rng.gauss(0, 1), 1) for _ in range(80)]
    for text, h in ONLINE_UNTIL_SPECS:
        mine, theirs = _online(ours, text, xs, ys), _online(rtamt, text, xs, ys)
        assert mine[h:] == pytest.approx(theirs[h:], abs=1e-12), text
        offline, _ = _both(text, {"x": xs, "y": ys})
        assert mine[h:] == pytest.approx(offline[: len(xs) - h], abs=1e-12), text


def test_online_update_is_the_specification_delayed_by_its_horizon() -> None:
    """Where a predicate sits beside a future operator, RTAMT 0.4.10's past-time form delays
    it twice (around the predicate and around each of its variables), so its values are those
    of another formula; ours are the specification's own, `horizon` samples late."""
    text = "(x >= 0) and eventually[0,2](y >= 1)"
    rng = random.Random(3)
    xs = [round(rng.gauss(0, 1), 1) for _ in range(40)]
    ys = [round(rng.gauss(0, 1), 1) for _ in range(40)]
    mine, theirs = _online(ours, text, xs, ys), _online(rtamt, text, xs, ys)
    offline, _ = _both(text, {"x": xs, "y": ys})
    h = 2
    assert mine[h:] == pytest.approx(offline[: len(xs) - h])
    assert mine != theirs  # RTAMT's differ: documented in docs/rtamt.md


def test_what_is_not_covered_is_refused_with_a_reason() -> None:
    spec = ours.StlDiscreteTimeSpecification()
    spec.declare_var("x", "float")
    spec.declare_var("y", "float")
    spec.spec = "(x >= 0) iff (y >= 0)"
    with pytest.raises(ours.RTAMTException, match="implies"):
        spec.parse()
    spec.spec = "always (x >= 0)"
    spec.parse()
    with pytest.raises(ours.RTAMTException, match="no upper bound"):
        spec.pastify()
    spec.spec = "z >= 0"
    spec.parse()  # as RTAMT: z is declared implicitly (a warning) ...
    with pytest.raises(ours.RTAMTException, match="z"):
        spec.evaluate({"time": [0, 1], "x": [1.0, 2.0]})  # ... and has no values here
    spec.spec = "always[0,2] (x >= 0)"
    spec.parse()
    with pytest.raises(ours.RTAMTException, match="time"):
        spec.evaluate({"x": [1.0]})


def test_node_type_is_the_one_the_crosscheck_uses() -> None:
    assert Node("pred").op == "pred"


def test_bad_inputs_raise_rtamt_exceptions_not_python_errors() -> None:
    spec = ours.StlDiscreteTimeSpecification()
    spec.declare_var("a", "float")
    spec.spec = "eventually[0:1.5](a >= 1)"  # 1.5 steps of the default 1 s period
    with pytest.raises(ours.RTAMTException, match="multiple of the sampling period"):
        spec.parse()
        spec.evaluate({"time": [0, 1], "a": [1.0, 2.0]})
    with pytest.raises(ours.RTAMTException):
        spec.set_sampling_period("x")
    with pytest.raises(ours.RTAMTException):
        spec.declare_const("c", "float", "inf")
    spec.spec = "always[0:2] (a >= 1)"
    spec.parse()
    with pytest.raises(ours.RTAMTException, match="not numbers"):
        spec.evaluate({"time": [0, 1], "a": ["x", "y"]})
    spec.spec = 42  # type: ignore[assignment]
    with pytest.raises(ours.RTAMTException):
        spec.parse()
    spec.spec = "once[0:2] (a >= 1)"
    spec.parse()
    spec.pastify()
    with pytest.raises(ours.RTAMTException, match="time"):
        spec.update(None, [("a", 1.0)])
    with pytest.raises(ours.RTAMTException, match="pairs"):
        spec.update(0, 5)
    # Nothing was pushed by the refused calls: the first sample is still sample 0.
    assert spec.update(0, [("a", 3.0)]) == 2.0


def test_a_formula_of_constants_has_its_value_at_every_sample() -> None:
    for module in (ours, rtamt):
        spec = module.StlDiscreteTimeSpecification()
        spec.declare_var("a", "float")
        spec.declare_const("c", "float", 5)
        spec.spec = "eventually[1:1](c >= 2)"
        spec.parse()
        out = [v for _, v in spec.evaluate({"time": [0, 1, 2], "a": [0.0, 0.0, 0.0]})]
        assert out == [3.0, 3.0, -math.inf], module


# RTAMT's README, "Dense-time online monitor" and "Dense-time Offline Monitor".
README_DENSE_ONLINE = """
a1 = [(0, 3), (3, 2)]
b1 = [(0, 2), (2, 5), (4, 1), (7, -7)]
a2 = [(5, 6), (6, -2), (8, 7), (11, -1)]
b2 = [(10, 4)]
a3 = [(13, -6), (15, 0)]
b3 = [(15, 0)]
spec = rtamt.StlDenseTimeSpecification()
spec.name = 'STL dense-time specification'
spec.declare_var('a', 'float')
spec.spec = 'a>=2'
spec.parse()
out.append(spec.update(['a', a1], ['b', b1]))
out.append(spec.update(['a', a2], ['b', b2]))
out.append(spec.update(['a', a3], ['b', b3]))
"""
README_DENSE_OFFLINE = """
req = [[0.0, 0.0], [3.0, 6.0], [5.0, 0.0], [11.0, 0.0]]
gnt = [[0.0, 0.0], [7.0, 6.0], [9.0, 0.0], [11.0, 0.0]]
spec = rtamt.StlDenseTimeSpecification()
spec.name = 'STL Dense-time Offline Monitor'
spec.declare_var('req', 'float')
spec.declare_var('gnt', 'float')
spec.declare_var('out', 'float')
spec.set_var_io_type('req', 'input')
spec.set_var_io_type('gnt', 'output')
spec.spec = 'out = always((req>=3) implies (eventually[0:5](gnt>=3)))'
spec.parse()
out.append(spec.evaluate(['req', req], ['gnt', gnt]))
"""


def _returned(source: str, module: object) -> list[object]:
    out: list[object] = []
    exec(compile(source, "<example>", "exec"), {"rtamt": module, "out": out})
    return out


def test_readme_dense_examples_return_the_same() -> None:
    for source in (README_DENSE_ONLINE, README_DENSE_OFFLINE):
        theirs = _returned(source, rtamt)
        assert theirs and _returned(source, ours) == theirs


def _value_at(points: list[list[float]], t: float) -> float:
    """A piecewise-constant signal given by its change points, at `t`."""
    v = math.nan
    for s, x in points:
        if s <= t:
            v = x
    return v


def test_dense_time_equals_rtamt_as_signals() -> None:
    """Random formulas of predicates, connectives, timed and untimed windows, until, since
    and unless, future and past, over random irregular samples: pyshield's dense robustness
    equals RTAMT's at the middle of every piece of either, and past the last change."""
    rng = random.Random(99)
    ops = [
        "G",
        "F",
        "O",
        "H",
        "G*",
        "F*",
        "O*",
        "H*",
        "&",
        "|",
        "!",
        "->",
        "U",
        "S",
        "U*",
        "S*",
        "W",
    ]
    checked = compared = nan_probes = 0
    for _ in range(100):

        def signal() -> list[list[float]]:
            t, out = 0.0, []
            for _ in range(rng.randint(5, 30)):
                out.append([t, float(rng.randint(-4, 4)) / 2])
                t += rng.choice([0.5, 1.0, 1.5, 2.0, 0.25])
            return out

        x, y = signal(), signal()

        def gen(d: int) -> str:
            if d == 0 or rng.random() < 0.25:
                v = rng.choice(["x", "y"])
                return f"({v} {rng.choice(['>=', '<=', '>', '<'])} {rng.randint(-2, 2) / 2})"
            op = rng.choice(ops)
            if op in ("&", "|", "->"):
                word = {"&": "and", "|": "or", "->": "implies"}[op]
                return f"({gen(d - 1)} {word} {gen(d - 1)})"
            if op in ("U", "S", "W", "U*", "S*"):
                word = {"U": "until", "S": "since", "W": "unless"}[op[0]]
                a = rng.choice([0, 0, 0.5, 1])
                b = a + rng.choice([0.5, 1, 2.5])
                bounds = "" if op.endswith("*") else f"[{a}:{b}]"
                return f"({gen(d - 1)} {word}{bounds} {gen(d - 1)})"
            if op == "!":
                return f"(not {gen(d - 1)})"
            word = {"G": "always", "F": "eventually", "O": "once", "H": "historically"}[op[0]]
            if op.endswith("*"):
                return f"({word} {gen(d - 1)})"
            a = rng.choice([0, 0, 0.5, 1, 2])
            b = a + rng.choice([0, 0.5, 1, 2.5, 4])
            return f"({word}[{a}:{b}] {gen(d - 1)})"

        text = gen(3)
        results = []
        for module in (ours, rtamt):
            spec = module.StlDenseTimeSpecification()
            spec.declare_var("x", "float")
            spec.declare_var("y", "float")
            spec.spec = text
            spec.parse()
            results.append(spec.evaluate(["x", x], ["y", y]))
        mine, theirs = results
        end = max(p[0] for p in mine + theirs) + 1.0
        cuts = sorted({p[0] for p in mine + theirs} | {0.0, end})
        probes = [(a + b) / 2 for a, b in zip(cuts, cuts[1:])] + [end]
        for t in probes:
            a, b = _value_at(mine, t), _value_at(theirs, t)
            if math.isnan(b):
                # RTAMT 0.4.10's timed since gives NaN on some pieces (an `inf - inf` in its
                # window code); ours is a number there. Counted, not compared.
                nan_probes += 1
                continue
            assert a == b or abs(a - b) <= 1e-9, f"{text} at t={t}: ours {a}, RTAMT {b}"
            compared += 1
        checked += 1
    assert checked == 100
    assert compared > 50 * max(1, nan_probes), (compared, nan_probes)


def test_dense_time_refuses_rtamt_iff_with_a_reason() -> None:
    spec = ours.StlDenseTimeSpecification()
    spec.declare_var("x", "float")
    spec.spec = "(x >= 0) iff (x <= 1)"
    with pytest.raises(ours.RTAMTException, match="implies"):
        spec.parse()


def test_dense_update_forgets_what_no_later_update_reads() -> None:
    """A long stream of dense updates: each returns what evaluating the whole history would
    return from its first sample on, while the history kept stays as short as the formula's
    past reach (it grew with the stream, and each update re-read all of it)."""
    rng = random.Random(5)
    for text in (
        "historically[0:2](x >= 0) and once[0:1.5](y <= 1)",
        "always[0:1](x >= y) or (x >= 1) since[0:3] (y >= 0)",
        "eventually[0:2](x >= 1)",
    ):
        spec = ours.StlDenseTimeSpecification()
        spec.declare_var("x", "float")
        spec.declare_var("y", "float")
        spec.spec = text
        spec.parse()
        full: dict[str, list[list[float]]] = {"x": [], "y": []}
        t, longest = 0.0, 0
        for _ in range(150):
            chunk = {}
            for name in ("x", "y"):
                samples = []
                for _ in range(rng.randint(1, 3)):
                    t += rng.choice([0.25, 0.5, 1.0])
                    samples.append([t, float(rng.randint(-4, 4)) / 2])
                chunk[name] = samples
                full[name].extend(samples)
            start = min(s[0][0] for s in chunk.values())
            got = spec.update(["x", chunk["x"]], ["y", chunk["y"]])
            whole = ours.StlDenseTimeSpecification()
            whole.declare_var("x", "float")
            whole.declare_var("y", "float")
            whole.spec = text
            whole.parse()
            want = [p for p in whole.evaluate(["x", full["x"]], ["y", full["y"]]) if p[0] >= start]
            assert got == want, (text, start)
            longest = max(longest, *(len(s) for s in spec._history.values()))
        assert longest < 40, (text, longest)
    # An unbounded past operator reads back to the start: all of the history counts.
    assert pyshield.Formula("historically[0,3] (x >= 0)").past_horizon == 3
    assert pyshield.Formula("once (x >= 0) & F[0,5] (y >= 0)").past_horizon is None
