//! The abstract syntax of STL formulas.
//!
//! The parser produces a *normalised* tree: conjunctions and disjunctions are n-ary and never
//! directly nested in a node of the same kind, and arithmetic is kept as a linear combination
//! `c0 + c1*a1 + c2*a2 + ...` whose atoms are signals or `abs(...)` of another linear
//! combination. Printing a formula with `Display` gives text that parses back to an equal tree.
//!
//! Equality (`PartialEq`) compares structure only: source spans are ignored, so a formula
//! printed and parsed again compares equal to the original.

use crate::span::Span;

/// A parsed STL formula: a node kind and the span of source text it came from.
#[derive(Debug, Clone)]
pub struct Formula {
    /// What the node is.
    pub kind: FormulaKind,
    /// Where it came from in the source text.
    pub span: Span,
}

/// The kinds of formula node.
#[derive(Debug, Clone, PartialEq)]
pub enum FormulaKind {
    /// `true`.
    True,
    /// `false`.
    False,
    /// A bare name used as a formula: the region predicate `name >= 0`, where the signal
    /// `name` is the signed membership of that region (positive inside).
    Region(String),
    /// A comparison of two linear expressions.
    Predicate(Predicate),
    /// `!phi`.
    Not(Box<Formula>),
    /// `phi1 & phi2 & ...` (two or more operands, none of them a conjunction).
    And(Vec<Formula>),
    /// `phi1 | phi2 | ...` (two or more operands, none of them a disjunction).
    Or(Vec<Formula>),
    /// `phi1 -> phi2`.
    Implies(Box<Formula>, Box<Formula>),
    /// `G[a,b] phi`.
    Always(Interval, Box<Formula>),
    /// `F[a,b] phi`.
    Eventually(Interval, Box<Formula>),
    /// `once[a,b] phi`: `phi` held at some sample between `b` and `a` steps ago (a past-time
    /// operator: the window is cut at the trace's first sample).
    Once(Interval, Box<Formula>),
    /// `historically[a,b] phi`: `phi` held at every sample between `b` and `a` steps ago.
    Historically(Interval, Box<Formula>),
    /// `phi1 U[a,b] phi2`, with the paper's semantics: `phi1` holds up to and including the
    /// witness of `phi2`. Without an interval (`[0, UNBOUNDED]`): over the rest of the trace.
    Until(Interval, Box<Formula>, Box<Formula>),
    /// `phi1 S[a,b] phi2` (`since`), the past mirror of until: `phi2` held at some sample
    /// between `b` and `a` steps ago, and `phi1` from that sample up to now, both included.
    /// Without an interval: over the whole past.
    Since(Interval, Box<Formula>, Box<Formula>),
    /// `phi1 W[a,b] phi2` (`unless`, weak until): `G[0,b] phi1 | phi1 U[a,b] phi2`.
    Unless(Interval, Box<Formula>, Box<Formula>),
    /// `phi1 <-> phi2` (`iff`): `(phi1 & phi2) | (!phi1 & !phi2)`.
    Iff(Box<Formula>, Box<Formula>),
    /// `phi1 xor phi2`: `!(phi1 <-> phi2)`.
    Xor(Box<Formula>, Box<Formula>),
}

/// A closed interval `[lo, hi]` of whole time steps, `lo <= hi`. `once` and `historically`
/// without an interval are `[0, UNBOUNDED]`: the whole past.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Interval {
    /// Lower bound (steps).
    pub lo: u32,
    /// Upper bound (steps).
    pub hi: u32,
}

/// A comparison operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Cmp {
    /// `<`
    Lt,
    /// `<=`
    Le,
    /// `>`
    Gt,
    /// `>=`
    Ge,
}

impl Interval {
    /// The upper bound of a past-time operator written without an interval (`once phi`):
    /// every earlier sample of any trace this crate can hold.
    pub const UNBOUNDED: u32 = u32::MAX;

    /// `[0, UNBOUNDED]`.
    pub const ALL_PAST: Interval = Interval { lo: 0, hi: Interval::UNBOUNDED };

    /// `[0, UNBOUNDED]` of a future-time operator written without an interval (`G phi`): the
    /// rest of the trace. The same value as [`ALL_PAST`](Self::ALL_PAST).
    pub const ALL_FUTURE: Interval = Interval::ALL_PAST;

    /// Whether the upper bound is [`UNBOUNDED`](Self::UNBOUNDED).
    pub fn is_unbounded(self) -> bool {
        self.hi == Interval::UNBOUNDED
    }
}

impl Cmp {
    /// The operator's text.
    pub fn symbol(self) -> &'static str {
        match self {
            Cmp::Lt => "<",
            Cmp::Le => "<=",
            Cmp::Gt => ">",
            Cmp::Ge => ">=",
        }
    }

    /// Whether the comparison is strict (`<` or `>`).
    pub fn is_strict(self) -> bool {
        matches!(self, Cmp::Lt | Cmp::Gt)
    }
}

/// `lhs cmp rhs`. Its robustness is `lhs - rhs` for `>=`/`>` and `rhs - lhs` for `<=`/`<`.
#[derive(Debug, Clone, PartialEq)]
pub struct Predicate {
    /// Left-hand side.
    pub lhs: Expr,
    /// The comparison.
    pub cmp: Cmp,
    /// Right-hand side.
    pub rhs: Expr,
}

/// A linear combination `constant + sum(coeff * atom)`.
///
/// Terms keep the order in which they appear in the source; like terms are not merged.
/// Zero constants and coefficients are always `+0.0`.
#[derive(Debug, Clone, PartialEq)]
pub struct Expr {
    /// The terms, in source order.
    pub terms: Vec<Term>,
    /// The constant part (finite).
    pub constant: f64,
}

/// `coeff * atom`.
#[derive(Debug, Clone, PartialEq)]
pub struct Term {
    /// The coefficient (finite).
    pub coeff: f64,
    /// What it multiplies.
    pub atom: Atom,
}

/// A non-constant factor of a term.
#[derive(Debug, Clone)]
pub enum Atom {
    /// A signal by name.
    Signal {
        /// The signal's name.
        name: String,
        /// Where the name appears in the source.
        span: Span,
    },
    /// `abs(expr)`.
    Abs(Box<Expr>),
    /// `sqrt(expr)`.
    Sqrt(Box<Expr>),
    /// `exp(expr)`.
    Exp(Box<Expr>),
    /// `a * b` with neither side constant.
    Mul(Box<Expr>, Box<Expr>),
    /// `a / b` with a non-constant divisor.
    Div(Box<Expr>, Box<Expr>),
    /// `pow(a, b)`: `a` to the power `b`, not both constant.
    Pow(Box<Expr>, Box<Expr>),
}

impl PartialEq for Formula {
    fn eq(&self, other: &Self) -> bool {
        self.kind == other.kind
    }
}

impl PartialEq for Atom {
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (Atom::Signal { name: a, .. }, Atom::Signal { name: b, .. }) => a == b,
            (Atom::Abs(a), Atom::Abs(b))
            | (Atom::Sqrt(a), Atom::Sqrt(b))
            | (Atom::Exp(a), Atom::Exp(b)) => a == b,
            (Atom::Mul(a, b), Atom::Mul(c, d))
            | (Atom::Div(a, b), Atom::Div(c, d))
            | (Atom::Pow(a, b), Atom::Pow(c, d)) => a == c && b == d,
            _ => false,
        }
    }
}

/// `+0.0` for any zero, the value otherwise: keeps `-0.0` out of the tree.
pub(crate) fn unsigned_zero(x: f64) -> f64 {
    if x == 0.0 { 0.0 } else { x }
}

impl Expr {
    /// A constant expression.
    pub fn constant(value: f64) -> Self {
        Expr { terms: Vec::new(), constant: unsigned_zero(value) }
    }

    /// The expression `1 * name`.
    pub fn signal(name: impl Into<String>, span: Span) -> Self {
        Expr {
            terms: vec![Term { coeff: 1.0, atom: Atom::Signal { name: name.into(), span } }],
            constant: 0.0,
        }
    }

    /// Whether every term is linear in the signals (no `*`, `/`, `sqrt`, `exp`, `pow` of
    /// signals; `abs` of a linear expression counts as linear): the first offending term's
    /// atom otherwise.
    pub fn nonlinear_atom(&self) -> Option<&Atom> {
        self.terms.iter().map(|t| &t.atom).find(|a| match a {
            Atom::Signal { .. } => false,
            Atom::Abs(e) => e.nonlinear_atom().is_some(),
            _ => true,
        })
    }

    /// Whether the expression has no terms.
    pub fn is_constant(&self) -> bool {
        self.terms.is_empty()
    }

    /// If the expression is exactly one signal with coefficient 1 and no constant, its name.
    pub fn as_bare_signal(&self) -> Option<(&str, Span)> {
        match self.terms.as_slice() {
            [Term { coeff, atom: Atom::Signal { name, span } }]
                if *coeff == 1.0 && self.constant == 0.0 =>
            {
                Some((name, *span))
            }
            _ => None,
        }
    }

    /// Every signal the expression reads, with its span, in source order (repeats included).
    pub(crate) fn visit_signals<'a>(&'a self, f: &mut impl FnMut(&'a str, Span)) {
        for term in &self.terms {
            match &term.atom {
                Atom::Signal { name, span } => f(name, *span),
                Atom::Abs(a) | Atom::Sqrt(a) | Atom::Exp(a) => a.visit_signals(f),
                Atom::Mul(a, b) | Atom::Div(a, b) | Atom::Pow(a, b) => {
                    a.visit_signals(f);
                    b.visit_signals(f);
                }
            }
        }
    }
}

/// Operands of a conjunction (`and`) or disjunction, with the operands of those of the same
/// kind spliced in: the parser's normal form. A first operand's list is reused, so building a
/// long chain left to right costs O(1) per operand.
pub(crate) fn spliced(operands: impl IntoIterator<Item = Formula>, and: bool) -> Vec<Formula> {
    let mut out: Vec<Formula> = Vec::new();
    for f in operands {
        let inner = match f.kind {
            FormulaKind::And(fs) if and => fs,
            FormulaKind::Or(fs) if !and => fs,
            kind => {
                out.push(Formula::new(kind, f.span));
                continue;
            }
        };
        if out.is_empty() {
            out = inner;
        } else {
            out.extend(inner);
        }
    }
    out
}

impl Formula {
    /// A node with the given kind and span.
    pub fn new(kind: FormulaKind, span: Span) -> Self {
        Formula { kind, span }
    }

    /// The formula's horizon `hrz`: how many samples after `t` evaluating it at `t` needs.
    ///
    /// `hrz(pred) = 0`, `hrz(G[a,b] phi) = hrz(F[a,b] phi) = b + hrz(phi)`,
    /// `hrz(phi1 U[a,b] phi2) = b + max(hrz(phi1), hrz(phi2))`, Boolean operators take the
    /// maximum of their operands. Computed in `u64`, so it cannot overflow for any formula the
    /// parser accepts.
    pub fn horizon(&self) -> u64 {
        match &self.kind {
            FormulaKind::True
            | FormulaKind::False
            | FormulaKind::Region(_)
            | FormulaKind::Predicate(_) => 0,
            FormulaKind::Not(f) => f.horizon(),
            FormulaKind::And(fs) | FormulaKind::Or(fs) => {
                fs.iter().map(Formula::horizon).max().unwrap_or(0)
            }
            FormulaKind::Always(i, f) | FormulaKind::Eventually(i, f) => {
                u64::from(i.hi) + f.horizon()
            }
            FormulaKind::Until(i, a, b) | FormulaKind::Unless(i, a, b) => {
                u64::from(i.hi) + a.horizon().max(b.horizon())
            }
            FormulaKind::Implies(a, b) | FormulaKind::Iff(a, b) | FormulaKind::Xor(a, b) => {
                a.horizon().max(b.horizon())
            }
            // The past costs no future samples.
            FormulaKind::Once(_, f) | FormulaKind::Historically(_, f) => f.horizon(),
            FormulaKind::Since(_, a, b) => a.horizon().max(b.horizon()),
        }
    }

    /// Whether no future-time operator is unbounded (`G phi`, `F phi`, `p U q`, `p W q`
    /// without an interval): the formulas with a finite horizon, which strict mode and the
    /// online monitor need.
    pub fn is_bounded_future(&self) -> bool {
        self.unbounded_future().is_none()
    }

    /// The first future-time operator without an upper bound, if any.
    pub fn unbounded_future(&self) -> Option<&Formula> {
        match &self.kind {
            FormulaKind::True
            | FormulaKind::False
            | FormulaKind::Region(_)
            | FormulaKind::Predicate(_) => None,
            FormulaKind::Always(i, a) | FormulaKind::Eventually(i, a) => {
                if i.is_unbounded() {
                    Some(self)
                } else {
                    a.unbounded_future()
                }
            }
            FormulaKind::Until(i, a, b) | FormulaKind::Unless(i, a, b) => {
                if i.is_unbounded() {
                    Some(self)
                } else {
                    a.unbounded_future().or_else(|| b.unbounded_future())
                }
            }
            FormulaKind::Not(a) | FormulaKind::Once(_, a) | FormulaKind::Historically(_, a) => {
                a.unbounded_future()
            }
            FormulaKind::And(fs) | FormulaKind::Or(fs) => {
                fs.iter().find_map(Formula::unbounded_future)
            }
            FormulaKind::Implies(a, b)
            | FormulaKind::Since(_, a, b)
            | FormulaKind::Iff(a, b)
            | FormulaKind::Xor(a, b) => a.unbounded_future().or_else(|| b.unbounded_future()),
        }
    }

    /// How many samples before `t` the value at `t` can read: the past-time operators' reach
    /// (0 for a future-time formula).
    pub fn past_horizon(&self) -> u64 {
        match &self.kind {
            FormulaKind::True
            | FormulaKind::False
            | FormulaKind::Region(_)
            | FormulaKind::Predicate(_) => 0,
            FormulaKind::Not(f) => f.past_horizon(),
            FormulaKind::And(fs) | FormulaKind::Or(fs) => {
                fs.iter().map(Formula::past_horizon).max().unwrap_or(0)
            }
            FormulaKind::Implies(a, b)
            | FormulaKind::Until(_, a, b)
            | FormulaKind::Unless(_, a, b)
            | FormulaKind::Iff(a, b)
            | FormulaKind::Xor(a, b) => a.past_horizon().max(b.past_horizon()),
            FormulaKind::Since(i, a, b) => u64::from(i.hi) + a.past_horizon().max(b.past_horizon()),
            // A future window at `t` looks from `t + a` on: it reaches no earlier than its
            // operand does.
            FormulaKind::Always(_, f) | FormulaKind::Eventually(_, f) => f.past_horizon(),
            FormulaKind::Once(i, f) | FormulaKind::Historically(i, f) => {
                u64::from(i.hi) + f.past_horizon()
            }
        }
    }

    /// The names of all signals the formula reads (region names included), each once, in order
    /// of first appearance.
    pub fn signals(&self) -> Vec<&str> {
        let mut out: Vec<&str> = Vec::new();
        self.visit_signals(&mut |name, _| {
            if !out.contains(&name) {
                out.push(name);
            }
        });
        out
    }

    /// Calls `f` with every signal reference and its span, in source order.
    pub(crate) fn visit_signals<'a>(&'a self, f: &mut impl FnMut(&'a str, Span)) {
        match &self.kind {
            FormulaKind::Region(name) => f(name, self.span),
            FormulaKind::Predicate(p) => {
                p.lhs.visit_signals(f);
                p.rhs.visit_signals(f);
            }
            _ => self.for_each_child(|c| c.visit_signals(f)),
        }
    }

    /// Calls `f` with each operand (none for a leaf), in order.
    pub fn for_each_child<'a>(&'a self, mut f: impl FnMut(&'a Formula)) {
        match &self.kind {
            FormulaKind::True
            | FormulaKind::False
            | FormulaKind::Region(_)
            | FormulaKind::Predicate(_) => {}
            FormulaKind::Not(a)
            | FormulaKind::Always(_, a)
            | FormulaKind::Eventually(_, a)
            | FormulaKind::Once(_, a)
            | FormulaKind::Historically(_, a) => f(a),
            FormulaKind::And(fs) | FormulaKind::Or(fs) => fs.iter().for_each(f),
            FormulaKind::Implies(a, b)
            | FormulaKind::Until(_, a, b)
            | FormulaKind::Since(_, a, b)
            | FormulaKind::Unless(_, a, b)
            | FormulaKind::Iff(a, b)
            | FormulaKind::Xor(a, b) => {
                f(a);
                f(b);
            }
        }
    }

    /// How many formula nodes the tree has (predicates count one).
    pub fn size(&self) -> usize {
        let mut n = 1;
        self.for_each_child(|c| n += c.size());
        n
    }

    /// Nesting depth of the tree (a leaf has depth 1).
    pub fn depth(&self) -> usize {
        let mut d = 0;
        self.for_each_child(|c| d = d.max(c.depth()));
        1 + d
    }
}
