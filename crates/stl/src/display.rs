//! Printing formulas as text that parses back to the same tree.
//!
//! The printer uses the symbol spellings (`G`, `F`, `U`, `!`, `&`, `|`, `->`), the fewest
//! parentheses the precedence needs, and puts comparisons that are operands of a temporal
//! operator or of `!` in parentheses for readability: `G[0,10] (x >= 0)`.

use std::fmt::{self, Display, Formatter, Write};

use crate::ast::{Atom, Expr, Formula, FormulaKind, Interval, Predicate};

/// Binding strength of a node as printed; a child weaker than its context gets parentheses.
fn precedence(kind: &FormulaKind) -> u8 {
    match kind {
        FormulaKind::Implies(..) | FormulaKind::Iff(..) | FormulaKind::Xor(..) => 1,
        FormulaKind::Or(_) => 2,
        FormulaKind::And(_) => 3,
        FormulaKind::Until(..) | FormulaKind::Since(..) | FormulaKind::Unless(..) => 4,
        FormulaKind::Not(_)
        | FormulaKind::Always(..)
        | FormulaKind::Eventually(..)
        | FormulaKind::Once(..)
        | FormulaKind::Historically(..) => 5,
        FormulaKind::Predicate(_) => 6,
        FormulaKind::True | FormulaKind::False | FormulaKind::Region(_) => 7,
    }
}

/// Writes `child`, in parentheses when its precedence is below `min`.
fn child(f: &mut Formatter<'_>, child: &Formula, min: u8) -> fmt::Result {
    if precedence(&child.kind) < min { write!(f, "({child})") } else { write!(f, "{child}") }
}

/// Writes an operand of a unary or temporal operator: comparisons go in parentheses.
fn operand(f: &mut Formatter<'_>, c: &Formula, min: u8) -> fmt::Result {
    let min = if matches!(c.kind, FormulaKind::Predicate(_)) { 7 } else { min };
    child(f, c, min)
}

impl Display for Interval {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        write!(f, "[{},{}]", self.lo, self.hi)
    }
}

/// An operator's interval as written: nothing for `[0, UNBOUNDED]` (`G phi`, `once phi`).
struct Bounds(Interval);

impl Display for Bounds {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        match self.0 {
            Interval::ALL_PAST => Ok(()),
            Interval { lo, hi: Interval::UNBOUNDED } => write!(f, "[{lo},inf]"),
            i => write!(f, "{i}"),
        }
    }
}

impl Display for Formula {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        match &self.kind {
            FormulaKind::True => f.write_str("true"),
            FormulaKind::False => f.write_str("false"),
            FormulaKind::Region(name) => f.write_str(name),
            FormulaKind::Predicate(p) => write!(f, "{p}"),
            FormulaKind::Not(a) => {
                f.write_char('!')?;
                operand(f, a, 5)
            }
            FormulaKind::Always(i, a) => {
                write!(f, "G{} ", Bounds(*i))?;
                operand(f, a, 5)
            }
            FormulaKind::Eventually(i, a) => {
                write!(f, "F{} ", Bounds(*i))?;
                operand(f, a, 5)
            }
            FormulaKind::Once(i, a) | FormulaKind::Historically(i, a) => {
                let word = if matches!(self.kind, FormulaKind::Once(..)) {
                    "once"
                } else {
                    "historically"
                };
                write!(f, "{word}{} ", Bounds(*i))?;
                operand(f, a, 5)
            }
            FormulaKind::And(fs) | FormulaKind::Or(fs) => {
                let (sep, min) =
                    if matches!(self.kind, FormulaKind::And(_)) { (" & ", 4) } else { (" | ", 3) };
                for (k, c) in fs.iter().enumerate() {
                    if k > 0 {
                        f.write_str(sep)?;
                    }
                    child(f, c, min)?;
                }
                Ok(())
            }
            FormulaKind::Implies(a, b) => {
                child(f, a, 2)?;
                f.write_str(" -> ")?;
                child(f, b, 1)
            }
            FormulaKind::Iff(a, b) | FormulaKind::Xor(a, b) => {
                let word = if matches!(self.kind, FormulaKind::Iff(..)) { "<->" } else { "xor" };
                child(f, a, 2)?;
                write!(f, " {word} ")?;
                child(f, b, 1)
            }
            FormulaKind::Until(i, a, b)
            | FormulaKind::Since(i, a, b)
            | FormulaKind::Unless(i, a, b) => {
                let word = match self.kind {
                    FormulaKind::Until(..) => "U",
                    FormulaKind::Since(..) => "S",
                    _ => "W",
                };
                operand(f, a, 5)?;
                write!(f, " {word}{} ", Bounds(*i))?;
                operand(f, b, 4)
            }
        }
    }
}

impl Display for Predicate {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        write!(f, "{} {} {}", self.lhs, self.cmp.symbol(), self.rhs)
    }
}

/// Shortest text that parses back to `x`, without a trailing `.0` (`2`, `0.5`, `1e300`).
pub(crate) fn number(x: f64) -> String {
    let s = format!("{x:?}");
    match s.strip_suffix(".0") {
        Some(t) => t.to_owned(),
        None => s,
    }
}

impl Display for Atom {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        match self {
            Atom::Signal { name, .. } => f.write_str(name),
            Atom::Abs(e) => write!(f, "abs({e})"),
            Atom::Sqrt(e) => write!(f, "sqrt({e})"),
            Atom::Exp(e) => write!(f, "exp({e})"),
            Atom::Pow(a, b) => write!(f, "pow({a}, {b})"),
            // Factors in parentheses unless they are one atom with coefficient 1: the printed
            // product parses back to the same tree.
            Atom::Mul(a, b) => write!(f, "{} * {}", Factor(a), Factor(b)),
            Atom::Div(a, b) => write!(f, "{} / {}", Factor(a), Factor(b)),
        }
    }
}

/// A factor of a product or quotient: bare when it is a single atom with coefficient 1 and no
/// constant (not itself a product or quotient, which would re-associate), parenthesised
/// otherwise.
struct Factor<'a>(&'a Expr);

impl Display for Factor<'_> {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        let e = self.0;
        let one_atom = e.constant == 0.0
            && matches!(e.terms.as_slice(), [t] if t.coeff == 1.0
                && !matches!(t.atom, Atom::Mul(..) | Atom::Div(..)));
        let bare = one_atom || (e.terms.is_empty() && e.constant >= 0.0);
        if bare { write!(f, "{e}") } else { write!(f, "({e})") }
    }
}

impl Display for Expr {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        if self.terms.is_empty() {
            return f.write_str(&number(self.constant));
        }
        for (k, term) in self.terms.iter().enumerate() {
            let negative = term.coeff.is_sign_negative();
            let magnitude = term.coeff.abs();
            match (k, negative) {
                (0, false) => {}
                (0, true) => f.write_char('-')?,
                (_, false) => f.write_str(" + ")?,
                (_, true) => f.write_str(" - ")?,
            }
            if magnitude != 1.0 {
                write!(f, "{} * ", number(magnitude))?;
            }
            // `2 * (x * y)` and `-(x * y)`: without the parentheses the coefficient or the
            // sign would bind to the first factor.
            let product = matches!(term.atom, Atom::Mul(..) | Atom::Div(..));
            if product && (magnitude != 1.0 || (k == 0 && negative)) {
                write!(f, "({})", term.atom)?;
            } else {
                write!(f, "{}", term.atom)?;
            }
        }
        if self.constant != 0.0 {
            let sign = if self.constant < 0.0 { " - " } else { " + " };
            write!(f, "{sign}{}", number(self.constant.abs()))?;
        }
        Ok(())
    }
}
