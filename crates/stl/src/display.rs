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
        FormulaKind::Implies(..) => 1,
        FormulaKind::Or(_) => 2,
        FormulaKind::And(_) => 3,
        FormulaKind::Until(..) => 4,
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
                write!(f, "G{i} ")?;
                operand(f, a, 5)
            }
            FormulaKind::Eventually(i, a) => {
                write!(f, "F{i} ")?;
                operand(f, a, 5)
            }
            FormulaKind::Once(i, a) | FormulaKind::Historically(i, a) => {
                let word = if matches!(self.kind, FormulaKind::Once(..)) {
                    "once"
                } else {
                    "historically"
                };
                if *i == Interval::ALL_PAST {
                    write!(f, "{word} ")?;
                } else {
                    write!(f, "{word}{i} ")?;
                }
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
            FormulaKind::Until(i, a, b) => {
                operand(f, a, 5)?;
                write!(f, " U{i} ")?;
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
        }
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
            write!(f, "{}", term.atom)?;
        }
        if self.constant != 0.0 {
            let sign = if self.constant < 0.0 { " - " } else { " + " };
            write!(f, "{sign}{}", number(self.constant.abs()))?;
        }
        Ok(())
    }
}
