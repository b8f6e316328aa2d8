//! The parser's error type.

use std::fmt;

use crate::span::Span;

/// Why a formula text was rejected.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum ParseErrorKind {
    /// The text is empty or holds only white space.
    Empty,
    /// The bytes are not UTF-8 (only from [`parse_bytes`](crate::parse_bytes)).
    InvalidUtf8,
    /// A character that starts no token.
    UnexpectedChar(char),
    /// A `)` with no `(` to close.
    UnmatchedParen,
    /// An operator STL does not have, with a hint (`'=='; STL compares with ...`).
    Unsupported(&'static str),
    /// A malformed number such as `1e` or `.`.
    BadNumber,
    /// A number written directly before a name, as in `2x`.
    NumberFollowedByName,
    /// A number that does not fit in an `f64` (`1e999`).
    NumberOutOfRange,
    /// Something other than what the grammar allows here; the set is in
    /// [`ParseError::expected`].
    Expected {
        /// What was found instead.
        found: String,
        /// Where in the grammar we were, e.g. "after interval bound".
        context: &'static str,
    },
    /// An interval bound with a fraction or an exponent.
    BoundNotWhole(String),
    /// An interval bound of `u32::MAX` steps or more (`u32::MAX` means "no upper bound").
    BoundTooLarge(String),
    /// `[lo,hi]` with `hi < lo`.
    ReversedInterval {
        /// Lower bound as written.
        lo: u32,
        /// Upper bound as written.
        hi: u32,
    },
    /// More than [`MAX_DEPTH`](crate::parser::MAX_DEPTH) levels of operators or
    /// [`MAX_PARENS`](crate::parser::MAX_PARENS) levels of parentheses.
    TooDeep {
        /// The limit.
        limit: usize,
    },
    /// An arithmetic expression where a formula is needed (`x + 1 & y`).
    ExpectedFormula,
    /// A formula where an arithmetic expression is needed (`(x >= 1) + 2`).
    ExpectedExpression,
    /// `a < b < c`.
    ChainedComparison,
    /// A function of constants that is not a number (`sqrt(-1)`).
    NotANumber,
    /// A time (`1.5s`) where no sampling period converts it to steps.
    TimeWithoutPeriod(String),
    /// A time bound that is not a whole number of sampling periods.
    BoundNotMultiple {
        /// The bound as written.
        text: String,
        /// The sampling period, in seconds, as printed.
        period: String,
    },
    /// A time (`1.5s`) outside an interval.
    TimeOutsideInterval,
    /// A sampling period that is not a positive finite time (as printed, in seconds).
    BadSamplingPeriod(String),
    /// RTAMT's `iff` or `xor` in the RTAMT dialect: its robustness (`-|a - b|`, `|a - b|`) is
    /// not one this crate evaluates.
    RtamtIff(&'static str),
    /// The formula expands (RTAMT's until and since repeat an operand) to too many nodes.
    TooLarge {
        /// The limit.
        limit: usize,
    },
    /// Division by the constant zero.
    DivisionByZero,
    /// Arithmetic on constants that overflows `f64`.
    Overflow,
}

/// A formula that could not be parsed: what was wrong, where, and what would have been accepted.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseError {
    /// What was wrong.
    pub kind: ParseErrorKind,
    /// Where: a byte range on `char` boundaries (empty at the end of input).
    pub span: Span,
    /// What the parser would have accepted at `span`, as shown to users (`"']'"`, `"a number"`).
    pub expected: Vec<&'static str>,
}

impl ParseError {
    pub(crate) fn new(kind: ParseErrorKind, span: Span) -> Self {
        ParseError { kind, span, expected: Vec::new() }
    }

    pub(crate) fn expecting(
        expected: Vec<&'static str>,
        found: String,
        context: &'static str,
        span: Span,
    ) -> Self {
        ParseError { kind: ParseErrorKind::Expected { found, context }, span, expected }
    }

    /// The error with the source line and a caret under the span, ready to print.
    pub fn render(&self, source: &str) -> String {
        crate::diagnostic::render(source, self.span, &self.to_string())
    }
}

fn list(items: &[&str]) -> String {
    match items {
        [] => "something else".to_owned(),
        [one] => (*one).to_owned(),
        [init @ .., last] => format!("{} or {}", init.join(", "), last),
    }
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.kind {
            ParseErrorKind::Empty => f.write_str("empty formula"),
            ParseErrorKind::InvalidUtf8 => {
                write!(f, "formula text is not valid UTF-8 (at byte {})", self.span.start)
            }
            ParseErrorKind::UnexpectedChar(c) => {
                write!(f, "unexpected character {c:?}")?;
                let ascii = match c {
                    '≥' => ">=",
                    '≤' => "<=",
                    '∧' => "&",
                    '∨' => "|",
                    '¬' => "!",
                    '→' | '⇒' => "->",
                    '□' => "G",
                    '◇' | '◊' => "F",
                    _ => return Ok(()),
                };
                write!(f, "; write '{ascii}'")
            }
            ParseErrorKind::UnmatchedParen => f.write_str("unmatched ')'"),
            ParseErrorKind::Unsupported(what) => write!(f, "unsupported operator {what}"),
            ParseErrorKind::BadNumber => f.write_str("malformed number"),
            ParseErrorKind::NumberFollowedByName => {
                f.write_str("a number directly before a name: write a product as '2 * x'")
            }
            ParseErrorKind::NumberOutOfRange => f.write_str("number out of range for f64"),
            ParseErrorKind::Expected { found, context } => {
                write!(f, "expected {}", list(&self.expected))?;
                if !context.is_empty() {
                    write!(f, " {context}")?;
                }
                write!(f, ", found {found}")
            }
            ParseErrorKind::BoundNotWhole(text) => {
                write!(f, "interval bound '{text}' must be a whole number of steps")
            }
            ParseErrorKind::BoundTooLarge(text) => {
                write!(f, "interval bound {text} is too large (at most {} steps)", u32::MAX - 1)
            }
            ParseErrorKind::ReversedInterval { lo, hi } => {
                write!(f, "interval [{lo},{hi}]: upper bound below lower bound")
            }
            ParseErrorKind::TooDeep { limit } => {
                write!(f, "formula nested too deeply (more than {limit} levels)")
            }
            ParseErrorKind::ExpectedFormula => f.write_str(
                "expected a formula, found an arithmetic expression \
                 (compare it with <=, >=, < or >)",
            ),
            ParseErrorKind::ExpectedExpression => {
                f.write_str("expected an arithmetic expression, found a formula")
            }
            ParseErrorKind::ChainedComparison => {
                f.write_str("comparisons cannot be chained: join them with '&'")
            }
            ParseErrorKind::NotANumber => f.write_str("constant arithmetic is not a number"),
            ParseErrorKind::TimeWithoutPeriod(text) => write!(
                f,
                "interval bound {text} is a time, but no sampling period is set to turn it into \
                 steps (give one, or write the bound in steps)"
            ),
            ParseErrorKind::BoundNotMultiple { text, period } => write!(
                f,
                "interval bound {text} is not a whole number of sampling periods ({period} s)"
            ),
            ParseErrorKind::TimeOutsideInterval => f.write_str(
                "a time is only allowed as an interval bound (for a product write '2 * s')",
            ),
            ParseErrorKind::BadSamplingPeriod(p) => {
                write!(f, "sampling period {p} s: it must be a positive, finite time")
            }
            ParseErrorKind::RtamtIff(word) => write!(
                f,
                "RTAMT's '{word}' has the robustness {}, which is not a robustness of the \
                 connective (its sign is not its truth) and is not supported; write \
                 {}",
                if *word == "xor" { "|a - b|" } else { "-|a - b|" },
                if *word == "xor" {
                    "'not ((a implies b) and (b implies a))'"
                } else {
                    "'(a implies b) and (b implies a)'"
                }
            ),
            ParseErrorKind::TooLarge { limit } => write!(
                f,
                "the formula expands to more than {limit} nodes (RTAMT's until and since repeat \
                 their right operand)"
            ),
            ParseErrorKind::DivisionByZero => f.write_str("division by zero"),
            ParseErrorKind::Overflow => f.write_str("constant arithmetic overflows f64"),
        }
    }
}

impl std::error::Error for ParseError {}
