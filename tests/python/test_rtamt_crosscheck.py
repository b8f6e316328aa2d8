"""Differential test: `shieldsim robustness --truncate` against RTAMT's offline discrete monitor.

Random formulas (fixed seed) over random traces; every sample of every formula must agree with
RTAMT to 1e-9 absolute (equal infinities count as equal).

Until: our `p U[a,b] q` is the paper semantics, where p must also hold at the witness t'
(min over [t, t']); RTAMT's `until` takes p over [t, t'-1] only. So every `p U[a,b] q` is
rendered for RTAMT as `p until[a,b] (p and q)`, which is equal to the paper semantics.

Run (from the repo root, after `cargo build -p sim`):

    python3 -m venv /tmp/peers && /tmp/peers/bin/pip install -r tests/python/requirements.txt
    /tmp/peers/bin/python -m pytest tests/python -q

`SHIELDSIM=/path/to/shieldsim` overrides the binary (default: target/debug, then target/release).
"""

from __future__ import annotations

import math
import random
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest
import rtamt

SEED = 20240601
N_FORMULAS = 360
N_BATCHES = 9
TOL = 1e-9
MAX_DEPTH = 4
MAX_BOUND = 50


# --------------------------------------------------------------------------------------------
# Formula AST, rendered both ways
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Node:
    op: str  # "pred", "!", "&", "|", "->", "G", "F", "U", "O" (once), "H" (historically)
    kids: tuple[Node, ...] = ()
    a: int = 0
    b: int = 0
    ours_text: str = ""  # predicates only
    rt_text: str = ""  # predicates only


def ours(n: Node) -> str:
    """Our syntax, parenthesised generously (prefix operands extend over one comparison)."""
    if n.op == "pred":
        return f"({n.ours_text})"
    if n.op == "!":
        return f"!{ours(n.kids[0])}"
    if n.op in ("G", "F"):
        return f"{n.op}[{n.a},{n.b}] {ours(n.kids[0])}"
    if n.op in ("O", "H"):
        word = "once" if n.op == "O" else "historically"
        return f"{word}[{n.a},{n.b}] {ours(n.kids[0])}"
    if n.op in _UNARY_WORDS:
        return f"{_UNARY_WORDS[n.op]} {ours(n.kids[0])}"
    if n.op in ("U", "S", "W"):
        return f"({ours(n.kids[0])} {n.op}[{n.a},{n.b}] {ours(n.kids[1])})"
    if n.op in ("G*", "F*"):
        return f"{n.op[0]} {ours(n.kids[0])}"
    if n.op in ("U*", "S*", "W*"):
        return f"({ours(n.kids[0])} {n.op[0]} {ours(n.kids[1])})"
    return f"({ours(n.kids[0])} {n.op} {ours(n.kids[1])})"


_RT_BIN = {"&": "and", "|": "or", "->": "implies"}
# Operators without an interval, spelled the same in both languages: unbounded `once` and
# `historically` (the whole past), and RTAMT's one-step operators.
_UNARY_WORDS = {
    "O*": "once",
    "H*": "historically",
    "prev": "prev",
    "next": "next",
    "rise": "rise",
    "fall": "fall",
}


def rt(n: Node, rewrite_until: bool = True) -> str:
    """RTAMT syntax; `p U q` becomes `p until (p and q)` unless `rewrite_until` is False."""
    if n.op == "pred":
        return f"({n.rt_text})"
    if n.op == "!":
        return f"(not {rt(n.kids[0], rewrite_until)})"
    if n.op == "G":
        return f"(always[{n.a},{n.b}] {rt(n.kids[0], rewrite_until)})"
    if n.op == "F":
        return f"(eventually[{n.a},{n.b}] {rt(n.kids[0], rewrite_until)})"
    if n.op in ("O", "H"):
        word = "once" if n.op == "O" else "historically"
        return f"({word}[{n.a},{n.b}] {rt(n.kids[0], rewrite_until)})"
    if n.op in _UNARY_WORDS:
        return f"({_UNARY_WORDS[n.op]} {rt(n.kids[0], rewrite_until)})"
    if n.op in ("G*", "F*"):
        word = "always" if n.op == "G*" else "eventually"
        return f"({word} {rt(n.kids[0], rewrite_until)})"
    if n.op in ("U", "S", "W", "U*", "S*", "W*"):
        # Ours takes p at the witness too (until and since alike): RTAMT's `p until q` and
        # `p since q` leave it out, so q becomes `p and q`. Unless is written out as
        # `always[0,b] p or p until[a,b] q` over our until (RTAMT's `unless` uses its own).
        p, q = rt(n.kids[0], rewrite_until), rt(n.kids[1], rewrite_until)
        rhs = f"({p} and {q})" if rewrite_until else q
        bounds = "" if n.op.endswith("*") else f"[{n.a},{n.b}]"
        if n.op[0] == "W":
            keep = "always" if n.op == "W*" else f"always[0,{n.b}]"
            return f"(({keep} {p}) or ({p} until{bounds} {rhs}))"
        word = "until" if n.op[0] == "U" else "since"
        return f"({p} {word}{bounds} {rhs})"
    if n.op in ("<->", "xor"):
        # RTAMT's iff is -|a - b|, not a robustness of the equivalence (both sides strongly
        # true gives a negative value): ours is (a & b) | (!a & !b), equal to
        # (a -> b) & (b -> a), which RTAMT evaluates as we define it.
        a, b = rt(n.kids[0], rewrite_until), rt(n.kids[1], rewrite_until)
        iff = f"(({a} implies {b}) and ({b} implies {a}))"
        return iff if n.op == "<->" else f"(not {iff})"
    return f"({rt(n.kids[0], rewrite_until)} {_RT_BIN[n.op]} {rt(n.kids[1], rewrite_until)})"


def ops_in(n: Node) -> set[str]:
    s = {n.op}
    for k in n.kids:
        s |= ops_in(k)
    return s


def depth(n: Node) -> int:
    return 0 if n.op == "pred" else 1 + max(depth(k) for k in n.kids)


# --------------------------------------------------------------------------------------------
# Generator
# --------------------------------------------------------------------------------------------

_COEFS = ["0.5", "1", "2", "2.5", "3", "0.25", "1.5", "4"]
_CMPS = ["<=", ">=", "<", ">"]


def _const(rng: random.Random) -> str:
    r = rng.random()
    if r < 0.25:
        return "0"
    if r < 0.45:
        return str(rng.randint(-2, 2))
    c = round(rng.uniform(-2.5, 2.5), rng.choice([1, 2]))
    return repr(c)


def _lin(rng: random.Random, sig: list[str], max_terms: int) -> tuple[str, str]:
    """A linear expression c1*v1 +/- c2*v2 ...; returns (ours, rtamt) texts."""
    k = rng.randint(1, min(max_terms, len(sig)))
    vs = rng.sample(sig, k)
    o_text = r_text = ""
    for i, v in enumerate(vs):
        c = rng.choice(_COEFS)
        o_term, r_term = (v, v) if c == "1" else (f"{c} * {v}", f"{c}*{v}")
        if i == 0:
            o_text, r_text = o_term, r_term
        else:
            sign = rng.choice(["+", "-"])
            o_text = f"{o_text} {sign} {o_term}"
            # RTAMT 0.4.10 parses `a - b + c` as `a - (b + c)`, so its text is nested
            # explicitly, left-associative like ours: `(a - b) + c`.
            r_text = f"({r_text} {sign} {r_term})"
    return o_text, r_text


def gen_pred(rng: random.Random, sig: list[str]) -> Node:
    cmp = rng.choice(_CMPS)
    kind = rng.random()
    if kind < 0.35:  # v op c
        v = rng.choice(sig)
        c = _const(rng)
        o = r = f"{v} {cmp} {c}"
    elif kind < 0.50:  # v op w
        v, w = rng.sample(sig, 2)
        o = r = f"{v} {cmp} {w}"
    elif kind < 0.75:  # linear op c
        lo, lr = _lin(rng, sig, 3)
        c = _const(rng)
        o, r = f"{lo} {cmp} {c}", f"{lr} {cmp} {c}"
    elif kind < 0.90:  # abs(linear) op c, sometimes scaled
        lo, lr = _lin(rng, sig, 2)
        c = repr(round(rng.uniform(0, 2), 1))
        if rng.random() < 0.3:
            s = rng.choice(["0.5", "2"])
            o, r = f"{s} * abs({lo}) {cmp} {c}", f"{s}*abs({lr}) {cmp} {c}"
        else:
            o, r = f"abs({lo}) {cmp} {c}", f"abs({lr}) {cmp} {c}"
    else:  # linear op linear (+ constant on the left)
        lo1, lr1 = _lin(rng, sig, 2)
        lo2, lr2 = _lin(rng, sig, 2)
        c = repr(round(rng.uniform(0, 1.5), 1))
        o, r = f"{lo1} + {c} {cmp} {lo2}", f"({lr1} + {c}) {cmp} {lr2}"
    return Node("pred", ours_text=o, rt_text=r)


def gen_nonlinear_pred(rng: random.Random, sig: list[str]) -> Node:
    """A predicate with products, quotients, square roots, exponentials or powers."""
    cmp = rng.choice(_CMPS)
    v, w = rng.choice(sig), rng.choice(sig)
    c = _const(rng)
    kind = rng.randrange(6)
    if kind == 0:
        o, r = f"{v} * {w} {cmp} {c}", f"{v}*{w} {cmp} {c}"
    elif kind == 1:
        o = f"sqrt(abs({v}) + 0.5 * abs({w})) {cmp} {c}"
        r = f"sqrt(abs({v}) + 0.5*abs({w})) {cmp} {c}"
    elif kind == 2:
        o, r = f"exp({v}) {cmp} {w} + 1", f"exp({v}) {cmp} ({w} + 1)"
    elif kind == 3:
        k = rng.choice(["2", "0.5", "3"])
        o, r = f"pow(abs({v}), {k}) {cmp} {w}", f"pow(abs({v}), {k}) {cmp} {w}"
    elif kind == 4:
        # RTAMT 0.4.10 reads `x/(` as part of a name (ROS topics): the dividend is bracketed.
        o, r = f"{v} / (1 + abs({w})) {cmp} {c}", f"({v})/(1 + abs({w})) {cmp} {c}"
    else:
        o, r = f"2 * ({v} * {w}) - {v} {cmp} {c}", f"(2*({v}*{w}) - {v}) {cmp} {c}"
    return Node("pred", ours_text=o, rt_text=r)


def gen_interval(rng: random.Random) -> tuple[int, int]:
    r = rng.random()
    if r < 0.15:  # a == b (point window), sometimes at 0
        a = rng.choice([0, rng.randint(1, MAX_BOUND)])
        return a, a
    if r < 0.55:  # a > 0
        a = rng.randint(1, MAX_BOUND - 1)
        return a, rng.randint(a, MAX_BOUND)
    if r < 0.85:  # [0, b]
        return 0, rng.randint(1, MAX_BOUND)
    return 0, rng.randint(1, 5)  # short windows


FUTURE_OPS = (["!", "&", "|", "->", "G", "F", "U"], [1, 2, 2, 1.2, 2, 2, 2])
WITH_PAST_OPS = (
    ["!", "&", "|", "->", "G", "F", "U", "O", "H", "O*", "H*", "prev", "next", "rise", "fall"],
    [1, 2, 2, 1, 1.5, 1.5, 1.5, 2.5, 2.5, 1, 1, 1, 1, 1, 1],
)


EXTENDED_OPS = (
    [
        "!",
        "&",
        "|",
        "G",
        "F",
        "U",
        "O",
        "H",
        "prev",
        "S",
        "S*",
        "W",
        "W*",
        "G*",
        "F*",
        "U*",
        "<->",
        "xor",
    ],
    [1, 1.5, 1.5, 1, 1, 1, 1, 1, 0.5, 2.5, 1.5, 2, 1, 1, 1, 1, 1.5, 1.5],
)


def gen_formula(
    rng: random.Random,
    sig: list[str],
    d: int,
    leaf_p: float = 0.15,
    ops: tuple[list[str], list[float]] = FUTURE_OPS,
    nonlinear: float = 0.0,
) -> Node:
    if d == 0 or rng.random() < leaf_p:
        return gen_nonlinear_pred(rng, sig) if rng.random() < nonlinear else gen_pred(rng, sig)
    op = rng.choices(ops[0], weights=ops[1])[0]
    sub = lambda: gen_formula(rng, sig, d - 1, ops=ops, nonlinear=nonlinear)  # noqa: E731
    if op == "!" or op in _UNARY_WORDS or op in ("G*", "F*"):
        return Node(op, (sub(),))
    if op in ("G", "F", "O", "H"):
        a, b = gen_interval(rng)
        return Node(op, (sub(),), a=a, b=b)
    left, right = sub(), sub()
    if op in ("U", "S", "W"):
        a, b = gen_interval(rng)
        return Node(op, (left, right), a=a, b=b)
    return Node(op, (left, right))


def gen_signal(rng: random.Random, n: int) -> list[float]:
    style = rng.random()
    if style < 0.4:  # rounded normal draws (1 decimal: many ties)
        vals = [round(rng.gauss(0, 1), 1) for _ in range(n)]
    elif style < 0.7:  # full-precision normal draws
        vals = [rng.gauss(0, 1) for _ in range(n)]
    elif style < 0.85:  # piecewise-constant plateaus (runs of equal values)
        vals = []
        while len(vals) < n:
            vals += [round(rng.gauss(0, 1), 2)] * rng.randint(1, 15)
        vals = vals[:n]
    else:  # a random walk, rounded to 0.5 (many exact ties with the thresholds)
        v, vals = 0.0, []
        for _ in range(n):
            v += rng.choice([-0.5, 0.0, 0.5])
            vals.append(v)
    # Sprinkle zeros, in runs, and exact integers.
    for _ in range(rng.randint(0, 4)):
        i = rng.randrange(n)
        for j in range(i, min(n, i + rng.randint(1, 6))):
            vals[j] = 0.0
    for _ in range(rng.randint(0, 3)):
        vals[rng.randrange(n)] = float(rng.randint(-2, 2))
    return vals


@dataclass
class Case:
    index: int
    formula: Node
    signals: dict[str, list[float]]

    @property
    def n(self) -> int:
        return len(next(iter(self.signals.values())))


def make_case(i: int) -> Case:
    rng = random.Random(SEED * 1000 + i)
    names = ["x", "y", "z"][: rng.choice([2, 2, 3])]
    n = rng.randint(60, 200)
    signals = {s: gen_signal(rng, n) for s in names}
    # A few bare predicates at the top (they check the arithmetic); mostly operators.
    return Case(i, gen_formula(rng, names, rng.randint(1, MAX_DEPTH), leaf_p=0.04), signals)


CASES = [make_case(i) for i in range(N_FORMULAS)]


def make_past_case(i: int) -> Case:
    """A formula with past-time operators (`once`, `historically`) among the others."""
    rng = random.Random(SEED * 7 + i)
    names = ["x", "y"]
    n = rng.randint(60, 160)
    signals = {s: gen_signal(rng, n) for s in names}
    return Case(i, gen_formula(rng, names, rng.randint(1, 3), 0.04, WITH_PAST_OPS), signals)


PAST_OPS = {"O", "H", *_UNARY_WORDS}


def make_extended_case(i: int) -> Case:
    """Since, unless, unbounded G/F/U/W, iff, xor and nonlinear predicates among the others."""
    rng = random.Random(SEED * 13 + i)
    names = ["x", "y"]
    n = rng.randint(60, 160)
    signals = {s: gen_signal(rng, n) for s in names}
    formula = gen_formula(rng, names, rng.randint(1, 3), 0.04, EXTENDED_OPS, nonlinear=0.4)
    return Case(i, formula, signals)


NEW_OPS = {"S", "S*", "W", "W*", "G*", "F*", "U*", "<->", "xor"}
EXTENDED_CASES = [
    c for c in (make_extended_case(i) for i in range(300)) if ops_in(c.formula) & NEW_OPS
]
PAST_CASES = [c for c in (make_past_case(i) for i in range(300)) if ops_in(c.formula) & PAST_OPS]
BATCHES = [CASES[k::N_BATCHES] for k in range(N_BATCHES)]


# --------------------------------------------------------------------------------------------
# Running both monitors
# --------------------------------------------------------------------------------------------


def write_csv(path: Path, signals: dict[str, list[float]]) -> None:
    names = list(signals)
    n = len(signals[names[0]])
    lines = ["t," + ",".join(names)]  # a `t` column is ignored by shieldsim
    for t in range(n):
        lines.append(f"{t}," + ",".join(repr(signals[s][t]) for s in names))
    path.write_text("\n".join(lines) + "\n")


def run_ours(binary: Path, formula: str, csv: Path) -> list[float]:
    res = subprocess.run(
        [str(binary), "robustness", formula, "--trace", str(csv), "--truncate"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    if res.returncode != 0:
        raise AssertionError(
            f"shieldsim exited {res.returncode} on {formula!r} (trace {csv}):\n{res.stderr}"
        )
    return [float(line) for line in res.stdout.split()]


def run_rtamt(text: str, signals: dict[str, list[float]]) -> list[float]:
    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    for s in signals:
        spec.declare_var(s, "float")
    spec.spec = text
    spec.parse()
    n = len(next(iter(signals.values())))
    data = {"time": list(range(n))}
    data.update({s: list(v) for s, v in signals.items()})
    out = spec.evaluate(data)
    assert [t for t, _ in out] == list(range(n)), "RTAMT returned unexpected time stamps"
    return [float(v) for _, v in out]


def same(a: float, b: float) -> bool:
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= TOL  # NaN never compares equal


def first_diff(ours_v: list[float], theirs: list[float]) -> int | None:
    if len(ours_v) != len(theirs):
        return min(len(ours_v), len(theirs))
    for t, (a, b) in enumerate(zip(ours_v, theirs)):
        if not same(a, b):
            return t
    return None


def describe(
    case: Case, rt_text: str, ours_v: list[float], theirs: list[float], t: int, csv: Path
) -> str:
    a = ours_v[t] if t < len(ours_v) else "<missing>"
    b = theirs[t] if t < len(theirs) else "<missing>"
    return (
        f"case #{case.index} (N={case.n}, trace {csv}):\n"
        f"  ours:  {ours(case.formula)}\n"
        f"  rtamt: {rt_text}\n"
        f"  lengths ours={len(ours_v)} rtamt={len(theirs)}; first differing t={t}: "
        f"shieldsim={a!r} rtamt={b!r}"
    )


# --------------------------------------------------------------------------------------------
# Tests
# --------------------------------------------------------------------------------------------


def test_generator_coverage() -> None:
    """The corpus exercises every operator, depths 1..4, a>0 and a==b windows, bounds to 50."""
    all_ops: set[str] = set()
    depths: set[int] = set()
    windows: list[tuple[int, int]] = []
    pred_texts: list[str] = []

    def walk(n: Node) -> None:
        if n.op in ("G", "F", "U"):
            windows.append((n.a, n.b))
        if n.op == "pred":
            pred_texts.append(n.ours_text)
        for k in n.kids:
            walk(k)

    for c in CASES:
        all_ops |= ops_in(c.formula)
        depths.add(depth(c.formula))
        walk(c.formula)
    assert len(CASES) >= 300
    assert all_ops == {"pred", "!", "&", "|", "->", "G", "F", "U"}
    assert depths >= {1, 2, 3, 4} and max(depths) == MAX_DEPTH
    assert any(a > 0 and b > a for a, b in windows)
    assert any(a == b > 0 for a, b in windows) and any(a == b == 0 for a, b in windows)
    assert max(b for _, b in windows) == MAX_BOUND
    for needle in ("<=", ">=", " < ", " > ", "abs(", " * ", " - "):
        assert any(needle in p for p in pred_texts), needle
    assert {len(c.signals) for c in CASES} == {2, 3}


def disagreements(cases: list[Case], shieldsim: Path, tmp_path: Path) -> list[str]:
    """The cases where shieldsim and RTAMT differ on some sample, described."""
    failures = []
    for case in cases:
        csv = tmp_path / f"case{case.index:03d}.csv"
        write_csv(csv, case.signals)
        rt_text = rt(case.formula)
        ours_v = run_ours(shieldsim, ours(case.formula), csv)
        theirs = run_rtamt(rt_text, case.signals)
        t = first_diff(ours_v, theirs)
        if t is not None:
            failures.append(describe(case, rt_text, ours_v, theirs, t, csv))
    return failures


@pytest.mark.parametrize("batch", range(N_BATCHES), ids=lambda k: f"batch{k}")
def test_crosscheck_batch(batch: int, shieldsim: Path, tmp_path: Path) -> None:
    failures = disagreements(BATCHES[batch], shieldsim, tmp_path)
    assert not failures, f"{len(failures)} formula(s) disagree with RTAMT:\n" + "\n".join(failures)


def test_past_time_operators_against_rtamt(shieldsim: Path, tmp_path: Path) -> None:
    """`once[a,b]` and `historically[a,b]` (windows cut at the first sample), alone and nested
    with the future operators, against RTAMT on every sample."""
    cases = PAST_CASES[:100]
    assert len(cases) == 100
    seen = set().union(*(ops_in(c.formula) for c in cases))
    assert {"O", "H", "G", "F", "U", *_UNARY_WORDS} <= seen, seen
    failures = disagreements(cases, shieldsim, tmp_path)
    assert not failures, f"{len(failures)} formula(s) disagree with RTAMT:\n" + "\n".join(failures)


def test_new_operators_and_nonlinear_predicates_against_rtamt(
    shieldsim: Path, tmp_path: Path
) -> None:
    """Since (bounded and the whole past), unless, unbounded always/eventually/until/unless,
    iff, xor and predicates with *, /, sqrt, exp, pow, nested with the other operators, against
    RTAMT on every sample (through the identities in `rt`)."""
    cases = EXTENDED_CASES[:120]
    assert len(cases) == 120
    seen = set().union(*(ops_in(c.formula) for c in cases))
    assert NEW_OPS <= seen, NEW_OPS - seen
    preds = " ".join(ours(c.formula) for c in cases)
    for needle in ("sqrt(", "exp(", "pow(", " / ", " * "):
        assert needle in preds, needle
    failures = disagreements(cases, shieldsim, tmp_path)
    assert not failures, f"{len(failures)} formula(s) disagree with RTAMT:\n" + "\n".join(failures)


def ours_for_rtamt(n: Node) -> str:
    """Our syntax for the formula *as RTAMT means it* (its until and since leave the left
    operand out at the witness), through the identities of crates/stl/README.md:
    `rtamt(p until[a,b] q) = p U[a-1,b-1] s_next q` for `a >= 1`, and
    `q | p U[0,b-1] s_next q` for `a = 0` (`q` alone for `b = 0`); since alike with `s_prev`."""
    if n.op in ("U", "S"):
        p, q = ours_for_rtamt(n.kids[0]), ours_for_rtamt(n.kids[1])
        step = "s_next" if n.op == "U" else "s_prev"
        if n.a >= 1:
            return f"({p} {n.op}[{n.a - 1},{n.b - 1}] {step} {q})"
        if n.b == 0:
            return q
        return f"({q} | ({p} {n.op}[0,{n.b - 1}] {step} {q}))"
    if n.op == "pred":
        return ours(n)
    if n.op == "!":
        return f"!{ours_for_rtamt(n.kids[0])}"
    if len(n.kids) == 1:
        return ours(Node(n.op, (Node("pred", ours_text=ours_for_rtamt(n.kids[0])),), n.a, n.b))
    a, b = ours_for_rtamt(n.kids[0]), ours_for_rtamt(n.kids[1])
    return f"({a} {n.op} {b})"


def test_rtamt_until_and_since_through_the_identities(shieldsim: Path, tmp_path: Path) -> None:
    """RTAMT's own until and since (left operand not asked at the witness), written in our
    language through the identities, equal RTAMT on every sample."""
    ops = (["!", "&", "|", "G", "F", "U", "S", "O", "H"], [1, 1.5, 1.5, 1, 1, 3, 3, 1, 1])
    cases = []
    for i in range(100):
        rng = random.Random(SEED * 17 + i)
        names = ["x", "y"]
        n = rng.randint(60, 160)
        signals = {s: gen_signal(rng, n) for s in names}
        cases.append(Case(i, gen_formula(rng, names, rng.randint(1, 3), 0.04, ops), signals))
    cases = [c for c in cases if ops_in(c.formula) & {"U", "S"}]
    assert len(cases) >= 40
    failures = []
    for case in cases:
        csv = tmp_path / f"id{case.index:03d}.csv"
        write_csv(csv, case.signals)
        text = ours_for_rtamt(case.formula)
        ours_v = run_ours(shieldsim, text, csv)
        raw = rt(case.formula, rewrite_until=False)
        theirs = run_rtamt(raw, case.signals)
        t = first_diff(ours_v, theirs)
        if t is not None:
            failures.append(f"#{case.index}: ours {text}\n  rtamt {raw}\n  t={t}")
    assert not failures, "\n".join(failures)


def test_since_semantics_hand_case(shieldsim: Path, tmp_path: Path) -> None:
    """Where our since (p at the witness too) and RTAMT's differ: ours holds p at t'."""
    signals = {"x": [-1.0, 3.0], "y": [2.0, -4.0]}
    csv = tmp_path / "since.csv"
    write_csv(csv, signals)
    # p = x >= 0, q = y >= 0, window [0,1] at t = 1:
    #   ours:  max(min(q0, p0, p1), min(q1, p1)) = max(-1, -4) = -1
    #   RTAMT: max(min(q0, p1), q1)              = max( 2, -4) =  2
    ours_v = run_ours(shieldsim, "(x >= 0) S[0,1] (y >= 0)", csv)
    raw = run_rtamt("(x >= 0) since[0,1] (y >= 0)", signals)
    assert ours_v[1] == -1.0 and raw[1] == 2.0


def test_until_semantics_hand_case(shieldsim: Path, tmp_path: Path) -> None:
    """A case where paper and RTAMT until differ: ours must be the paper one."""
    signals = {"x": [1.0, -1.0, 3.0], "y": [-1.0, 2.0, -4.0]}
    csv = tmp_path / "until.csv"
    write_csv(csv, signals)
    # p = x >= 0, q = y >= 0, window [0,1] at t=0:
    #   paper:  max(min(q0, p0), min(q1, p0, p1)) = max(-1, -1) = -1
    #   RTAMT:  max(q0, min(q1, p0))              = max(-1,  1) =  1
    ours_v = run_ours(shieldsim, "(x >= 0) U[0,1] (y >= 0)", csv)
    raw = run_rtamt("(x >= 0) until[0,1] (y >= 0)", signals)
    rewritten = run_rtamt("(x >= 0) until[0,1] ((x >= 0) and (y >= 0))", signals)
    assert ours_v[0] == -1.0
    assert raw[0] == 1.0
    assert rewritten == ours_v
    # ... so the comparison used by the batches would flag an RTAMT-style until.
    assert first_diff(raw, ours_v) == 0


def test_corpus_detects_rtamt_style_until(shieldsim: Path, tmp_path: Path) -> None:
    """Had our until used RTAMT's semantics, the cross-check would fail on many formulas.

    For the first 40 formulas containing U, compare shieldsim with RTAMT *without* the
    `p and q` rewrite: they must disagree on a good share of them.
    """
    with_u = [c for c in CASES if "U" in ops_in(c.formula)][:40]
    assert len(with_u) == 40
    disagree = 0
    for case in with_u:
        csv = tmp_path / f"u{case.index:03d}.csv"
        write_csv(csv, case.signals)
        ours_v = run_ours(shieldsim, ours(case.formula), csv)
        raw = run_rtamt(rt(case.formula, rewrite_until=False), case.signals)
        disagree += first_diff(ours_v, raw) is not None
    assert disagree >= 10, f"only {disagree}/40 U-formulas are sensitive to the until semantics"
