//! Shared test helpers: random formulas (as trees in the parser's normal form), random traces,
//! and a reference evaluator written straight from the definitions.

#![allow(dead_code)]

use proptest::prelude::*;
use stl::Span;
use stl::ast::{Atom, Cmp, Expr, Formula, FormulaKind, Interval, Predicate, Term};

pub(crate) const SIGNALS: [&str; 3] = ["x", "y", "z"];

fn f(kind: FormulaKind) -> Formula {
    Formula::new(kind, Span::default())
}

fn coeff() -> impl Strategy<Value = f64> {
    prop_oneof![Just(1.0), Just(-1.0), Just(2.0), Just(-0.5), Just(0.25), Just(3.0)]
}

fn signal() -> impl Strategy<Value = String> {
    prop::sample::select(&SIGNALS[..]).prop_map(str::to_owned)
}

fn linear(depth: u32) -> BoxedStrategy<Expr> {
    let atom = if depth == 0 {
        signal().prop_map(|name| Atom::Signal { name, span: Span::default() }).boxed()
    } else {
        let inner = || linear(depth - 1);
        let abs = |e: Expr| {
            Box::new(Expr {
                terms: vec![Term { coeff: 1.0, atom: Atom::Abs(Box::new(e)) }],
                constant: 0.0,
            })
        };
        // Nonlinear atoms with operands that keep the arithmetic a number: square roots and
        // powers of absolute values, quotients by `1 + |e|`.
        prop_oneof![
            6 => signal().prop_map(|name| Atom::Signal { name, span: Span::default() }),
            2 => inner().prop_map(|e| Atom::Abs(Box::new(e))),
            1 => (inner(), inner()).prop_map(|(a, b)| Atom::Mul(Box::new(a), Box::new(b))),
            1 => (inner(), inner()).prop_map(move |(a, b)| {
                let mut d = *abs(b);
                d.constant = 1.0;
                Atom::Div(Box::new(a), Box::new(d))
            }),
            1 => inner().prop_map(move |e| Atom::Sqrt(abs(e))),
            1 => inner().prop_map(|e| Atom::Exp(Box::new(e))),
            1 => (inner(), prop_oneof![Just(2.0), Just(0.5), Just(3.0)])
                .prop_map(move |(e, k)| Atom::Pow(abs(e), Box::new(Expr::constant(k)))),
        ]
        .boxed()
    };
    (
        prop::collection::vec((coeff(), atom), 0..3),
        prop_oneof![Just(0.0), Just(0.5), Just(-1.0), Just(2.0)],
    )
        .prop_filter("abs needs a non-constant operand", move |(terms, _)| {
            depth == 1 || !terms.is_empty()
        })
        .prop_map(|(terms, constant)| Expr {
            terms: terms.into_iter().map(|(coeff, atom)| Term { coeff, atom }).collect(),
            constant,
        })
        .boxed()
}

fn cmp() -> impl Strategy<Value = Cmp> {
    prop_oneof![Just(Cmp::Lt), Just(Cmp::Le), Just(Cmp::Gt), Just(Cmp::Ge)]
}

fn interval(max: u32) -> impl Strategy<Value = Interval> {
    (0..=max, 0..=max).prop_map(|(a, b)| Interval { lo: a.min(b), hi: a.max(b) })
}

/// A past interval, or the whole past.
fn past_interval(max: u32) -> impl Strategy<Value = Interval> {
    prop_oneof![3 => interval(max), 1 => Just(Interval::ALL_PAST)]
}

fn leaf() -> impl Strategy<Value = Formula> {
    prop_oneof![
        6 => (linear(1), cmp(), linear(0)).prop_map(|(lhs, cmp, rhs)| f(FormulaKind::Predicate(Predicate { lhs, cmp, rhs }))),
        2 => signal().prop_map(|n| f(FormulaKind::Region(n))),
        1 => Just(f(FormulaKind::True)),
        1 => Just(f(FormulaKind::False)),
    ]
}

fn splice(children: Vec<Formula>, conjunction: bool) -> Vec<Formula> {
    let mut out = Vec::new();
    for c in children {
        match c.kind {
            FormulaKind::And(cs) if conjunction => out.extend(cs),
            FormulaKind::Or(cs) if !conjunction => out.extend(cs),
            kind => out.push(f(kind)),
        }
    }
    out
}

/// Random formulas of nesting depth up to `depth`, windows up to `window` steps.
pub(crate) fn formula(depth: u32, window: u32) -> BoxedStrategy<Formula> {
    leaf()
        .prop_recursive(depth, 64, 3, move |inner| {
            prop_oneof![
                inner.clone().prop_map(|a| f(FormulaKind::Not(Box::new(a)))),
                prop::collection::vec(inner.clone(), 2..4)
                    .prop_map(|cs| f(FormulaKind::And(splice(cs, true)))),
                prop::collection::vec(inner.clone(), 2..4)
                    .prop_map(|cs| f(FormulaKind::Or(splice(cs, false)))),
                (inner.clone(), inner.clone())
                    .prop_map(|(a, b)| f(FormulaKind::Implies(Box::new(a), Box::new(b)))),
                (interval(window), inner.clone())
                    .prop_map(|(i, a)| f(FormulaKind::Always(i, Box::new(a)))),
                (interval(window), inner.clone())
                    .prop_map(|(i, a)| f(FormulaKind::Eventually(i, Box::new(a)))),
                (interval(window), inner.clone())
                    .prop_map(|(i, a)| f(FormulaKind::Once(i, Box::new(a)))),
                (interval(window), inner.clone())
                    .prop_map(|(i, a)| f(FormulaKind::Historically(i, Box::new(a)))),
                (any::<bool>(), inner.clone()).prop_map(|(once, a)| {
                    let all = Interval::ALL_PAST;
                    f(if once {
                        FormulaKind::Once(all, Box::new(a))
                    } else {
                        FormulaKind::Historically(all, Box::new(a))
                    })
                }),
                (interval(window), inner.clone(), inner.clone())
                    .prop_map(|(i, a, b)| f(FormulaKind::Until(i, Box::new(a), Box::new(b)))),
                (past_interval(window), inner.clone(), inner.clone())
                    .prop_map(|(i, a, b)| f(FormulaKind::Since(i, Box::new(a), Box::new(b)))),
                (interval(window), inner.clone(), inner.clone())
                    .prop_map(|(i, a, b)| f(FormulaKind::Unless(i, Box::new(a), Box::new(b)))),
                (any::<bool>(), inner.clone(), inner.clone()).prop_map(|(iff, a, b)| {
                    let (a, b) = (Box::new(a), Box::new(b));
                    f(if iff { FormulaKind::Iff(a, b) } else { FormulaKind::Xor(a, b) })
                }),
                // Unbounded future operators (the rest of the trace): offline only.
                (0..4u8, inner.clone(), inner).prop_map(|(k, a, b)| {
                    let (all, a) = (Interval::ALL_FUTURE, Box::new(a));
                    f(match k {
                        0 => FormulaKind::Always(all, a),
                        1 => FormulaKind::Eventually(all, a),
                        2 => FormulaKind::Until(all, a, Box::new(b)),
                        _ => FormulaKind::Unless(all, a, Box::new(b)),
                    })
                }),
            ]
        })
        .boxed()
}

/// Random traces over [`SIGNALS`]: small integers and halves, so ties and zeros are common.
pub(crate) fn trace(max_len: usize) -> impl Strategy<Value = Vec<Vec<f64>>> {
    (1..=max_len).prop_flat_map(|n| {
        prop::collection::vec(
            prop::collection::vec((-6i32..=6).prop_map(|k| f64::from(k) / 2.0), n),
            3,
        )
    })
}

// ---------------------------------------------------------------------------------------------
// Reference semantics: the definitions of the crate docs, evaluated naively (O(N * window)).

fn column(name: &str) -> usize {
    SIGNALS.iter().position(|s| *s == name).expect("test signal")
}

fn expr(e: &Expr, tr: &[Vec<f64>], t: usize) -> f64 {
    let mut v = e.constant;
    for term in &e.terms {
        let x = match &term.atom {
            Atom::Signal { name, .. } => tr[column(name)][t],
            Atom::Abs(inner) => expr(inner, tr, t).abs(),
            Atom::Sqrt(inner) => expr(inner, tr, t).sqrt(),
            Atom::Exp(inner) => expr(inner, tr, t).exp(),
            Atom::Mul(a, b) => expr(a, tr, t) * expr(b, tr, t),
            Atom::Div(a, b) => expr(a, tr, t) / expr(b, tr, t),
            Atom::Pow(a, b) => expr(a, tr, t).powf(expr(b, tr, t)),
        };
        v += term.coeff * x;
    }
    v
}

/// Samples of a past window `[t-b, t-a]` cut at the start of the trace (empty for `t < a`).
fn past(t: usize, i: &Interval) -> std::ops::Range<usize> {
    match t.checked_sub(i.lo as usize) {
        Some(hi) => t.saturating_sub(i.hi as usize)..hi + 1,
        None => 0..0,
    }
}

/// Values of a time window `[t+a, t+b]` cut at the end of the trace.
fn window(t: usize, i: &Interval, n: usize) -> std::ops::Range<usize> {
    let lo = t + i.lo as usize;
    let hi = (t + i.hi as usize).min(n - 1);
    lo..(hi + 1).max(lo)
}

/// Reference robustness at `t`, truncated semantics.
pub(crate) fn rho(phi: &Formula, tr: &[Vec<f64>], t: usize) -> f64 {
    let n = tr[0].len();
    match &phi.kind {
        FormulaKind::True => f64::INFINITY,
        FormulaKind::False => f64::NEG_INFINITY,
        FormulaKind::Region(name) => tr[column(name)][t],
        FormulaKind::Predicate(p) => {
            let (l, r) = (expr(&p.lhs, tr, t), expr(&p.rhs, tr, t));
            match p.cmp {
                Cmp::Ge | Cmp::Gt => l - r,
                Cmp::Le | Cmp::Lt => r - l,
            }
        }
        FormulaKind::Not(a) => -rho(a, tr, t),
        FormulaKind::And(cs) => cs.iter().map(|c| rho(c, tr, t)).fold(f64::INFINITY, f64::min),
        FormulaKind::Or(cs) => cs.iter().map(|c| rho(c, tr, t)).fold(f64::NEG_INFINITY, f64::max),
        FormulaKind::Implies(a, b) => (-rho(a, tr, t)).max(rho(b, tr, t)),
        FormulaKind::Always(i, a) => {
            window(t, i, n).map(|s| rho(a, tr, s)).fold(f64::INFINITY, f64::min)
        }
        FormulaKind::Eventually(i, a) => {
            window(t, i, n).map(|s| rho(a, tr, s)).fold(f64::NEG_INFINITY, f64::max)
        }
        FormulaKind::Once(i, a) => {
            past(t, i).map(|s| rho(a, tr, s)).fold(f64::NEG_INFINITY, f64::max)
        }
        FormulaKind::Historically(i, a) => {
            past(t, i).map(|s| rho(a, tr, s)).fold(f64::INFINITY, f64::min)
        }
        FormulaKind::Until(i, a, b) => window(t, i, n)
            .map(|s| {
                let hold = (t..=s).map(|u| rho(a, tr, u)).fold(f64::INFINITY, f64::min);
                rho(b, tr, s).min(hold)
            })
            .fold(f64::NEG_INFINITY, f64::max),
        FormulaKind::Since(i, a, b) => past(t, i)
            .map(|s| {
                let hold = (s..=t).map(|u| rho(a, tr, u)).fold(f64::INFINITY, f64::min);
                rho(b, tr, s).min(hold)
            })
            .fold(f64::NEG_INFINITY, f64::max),
        FormulaKind::Unless(i, a, b) => {
            let keep = Interval { lo: 0, hi: i.hi };
            let always = window(t, &keep, n).map(|s| rho(a, tr, s)).fold(f64::INFINITY, f64::min);
            let until = f(FormulaKind::Until(*i, a.clone(), b.clone()));
            always.max(rho(&until, tr, t))
        }
        FormulaKind::Iff(a, b) => {
            let (x, y) = (rho(a, tr, t), rho(b, tr, t));
            x.min(y).max((-x).min(-y))
        }
        FormulaKind::Xor(a, b) => {
            let (x, y) = (rho(a, tr, t), rho(b, tr, t));
            -(x.min(y).max((-x).min(-y)))
        }
    }
}

/// Reference Boolean satisfaction at `t`, truncated semantics.
pub(crate) fn sat(phi: &Formula, tr: &[Vec<f64>], t: usize) -> bool {
    let n = tr[0].len();
    match &phi.kind {
        FormulaKind::True => true,
        FormulaKind::False => false,
        FormulaKind::Region(name) => tr[column(name)][t] >= 0.0,
        FormulaKind::Predicate(p) => {
            let (l, r) = (expr(&p.lhs, tr, t), expr(&p.rhs, tr, t));
            match p.cmp {
                Cmp::Ge => l >= r,
                Cmp::Gt => l > r,
                Cmp::Le => l <= r,
                Cmp::Lt => l < r,
            }
        }
        FormulaKind::Not(a) => !sat(a, tr, t),
        FormulaKind::And(cs) => cs.iter().all(|c| sat(c, tr, t)),
        FormulaKind::Or(cs) => cs.iter().any(|c| sat(c, tr, t)),
        FormulaKind::Implies(a, b) => !sat(a, tr, t) || sat(b, tr, t),
        FormulaKind::Always(i, a) => window(t, i, n).all(|s| sat(a, tr, s)),
        FormulaKind::Eventually(i, a) => window(t, i, n).any(|s| sat(a, tr, s)),
        FormulaKind::Once(i, a) => past(t, i).any(|s| sat(a, tr, s)),
        FormulaKind::Historically(i, a) => past(t, i).all(|s| sat(a, tr, s)),
        FormulaKind::Until(i, a, b) => {
            window(t, i, n).any(|s| sat(b, tr, s) && (t..=s).all(|u| sat(a, tr, u)))
        }
        FormulaKind::Since(i, a, b) => {
            past(t, i).any(|s| sat(b, tr, s) && (s..=t).all(|u| sat(a, tr, u)))
        }
        FormulaKind::Unless(i, a, b) => {
            let keep = Interval { lo: 0, hi: i.hi };
            window(t, &keep, n).all(|s| sat(a, tr, s))
                || sat(&f(FormulaKind::Until(*i, a.clone(), b.clone())), tr, t)
        }
        FormulaKind::Iff(a, b) => sat(a, tr, t) == sat(b, tr, t),
        FormulaKind::Xor(a, b) => sat(a, tr, t) != sat(b, tr, t),
    }
}

pub(crate) fn columns(tr: &[Vec<f64>]) -> Vec<&[f64]> {
    tr.iter().map(Vec::as_slice).collect()
}
