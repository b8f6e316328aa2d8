//! The crate's error type.

use std::fmt;

use crate::parser::ParseError;
use crate::span::Span;

/// Everything that can go wrong in this crate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// The formula text did not parse.
    #[error(transparent)]
    Parse(#[from] ParseError),
    /// The formula reads a signal the trace does not have.
    #[error("unknown signal '{name}'{}", Hint { suggestion: suggestion.as_deref(), available })]
    UnknownSignal {
        /// The name in the formula.
        name: String,
        /// Where the formula names it.
        span: Span,
        /// The closest available name, if it looks like a typo of it.
        suggestion: Option<String>,
        /// The names the trace has.
        available: Vec<String>,
    },
    /// Two signals of a trace share a name.
    #[error("signal '{name}' is given twice")]
    DuplicateSignal {
        /// The repeated name.
        name: String,
    },
    /// Signals of different lengths.
    #[error("signal '{name}' has {len} samples, but the trace has {expected}")]
    LengthMismatch {
        /// The offending signal.
        name: String,
        /// Its length.
        len: usize,
        /// The length of the other signals.
        expected: usize,
    },
    /// A NaN or infinite sample.
    #[error("signal '{signal}' has the non-finite value {value} at sample {index}")]
    NonFiniteSample {
        /// The signal.
        signal: String,
        /// The sample index.
        index: u64,
        /// The value found.
        value: f64,
    },
    /// Strict mode needs `horizon + 1` samples past the first evaluated time.
    #[error(
        "trace too short: evaluating at t = {t} needs samples up to {needed_last} \
         (horizon {horizon}), but the trace has {len}; use truncated mode to cut windows at \
         the last sample (`--truncate` of shieldsim, `truncate=True` in pyshield)"
    )]
    TraceTooShort {
        /// The time asked for.
        t: u64,
        /// The formula's horizon.
        horizon: u64,
        /// The last sample index strict evaluation at `t` needs.
        needed_last: u64,
        /// The trace length.
        len: usize,
    },
    /// A time outside the trace.
    #[error("time {t} is outside the trace (it has {len} samples)")]
    TimeOutOfRange {
        /// The time asked for.
        t: u64,
        /// The trace length.
        len: usize,
    },
    /// A predicate's arithmetic gave NaN (for example `inf - inf` after an overflow, the
    /// square root of a negative number, `0 / 0`).
    #[error(
        "predicate arithmetic is not a number at sample {t} (an overflow, a square root of a negative number, 0/0, ...)"
    )]
    Overflow {
        /// The predicate.
        span: Span,
        /// The sample.
        t: u64,
    },
    /// A predicate's arithmetic gave NaN in dense time, at a time of the signals' common span.
    #[error(
        "predicate arithmetic is not a number at time {time} (an overflow, a square root of a negative number, 0/0, ...)"
    )]
    DenseOverflow {
        /// The predicate.
        span: Span,
        /// The time (the start of the piece where it happens).
        time: f64,
    },
    /// An online sample with the wrong number of values.
    #[error("sample has {got} values, but the monitor reads {expected} signals")]
    SampleWidth {
        /// Values given.
        got: usize,
        /// Signals expected.
        expected: usize,
    },
    /// An operator without an upper bound (`G phi`, `F phi`, `p U q`, `p W q`) where a finite
    /// horizon is needed: strict mode and the online monitor.
    #[error("'{operator}' has no upper bound: {why}")]
    Unbounded {
        /// The operator as written.
        operator: String,
        /// Where it is.
        span: Span,
        /// Why it cannot be evaluated here, and what to do instead.
        why: &'static str,
    },
    /// The formula expands (`unless`, `iff`, `xor` repeat their operands) to more nodes than
    /// a monitor builds.
    #[error(
        "the formula expands to more than {limit} nodes (nested unless/iff/xor repeat their operands)"
    )]
    TooLarge {
        /// The limit.
        limit: usize,
        /// The operator where the limit was passed.
        span: Span,
    },
    /// A formula without a past-time form ([`Formula::pastify`](crate::Formula::pastify)).
    #[error("no past-time form: {why}")]
    Pastify {
        /// The operator.
        span: Span,
        /// Why.
        why: &'static str,
    },
    /// Something dense-time monitoring cannot do (yet), or dense-time signals it cannot read.
    #[error("dense time: {why}")]
    Dense {
        /// What.
        why: &'static str,
    },
    /// A sample pushed after the online monitor was finished (or failed).
    #[error("the online monitor has finished; create a new one for a new trace")]
    Finished,
}

struct Hint<'a> {
    suggestion: Option<&'a str>,
    available: &'a [String],
}

impl fmt::Display for Hint<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.suggestion, self.available) {
            (Some(s), _) => write!(f, " (did you mean '{s}'?)"),
            (None, []) => f.write_str(" (the trace has no signals)"),
            (None, names) => write!(f, " (the trace has: {})", names.join(", ")),
        }
    }
}

impl Error {
    /// Where in the formula text the error is, when it is about a part of the formula.
    pub fn span(&self) -> Option<Span> {
        match self {
            Error::Parse(e) => Some(e.span),
            Error::UnknownSignal { span, .. }
            | Error::Overflow { span, .. }
            | Error::DenseOverflow { span, .. }
            | Error::Unbounded { span, .. }
            | Error::TooLarge { span, .. }
            | Error::Pastify { span, .. } => Some(*span),
            _ => None,
        }
    }

    /// The message, with the formula line and a caret under the span where there is one.
    pub fn render(&self, source: &str) -> String {
        match self.span() {
            Some(span) => crate::diagnostic::render(source, span, &self.to_string()),
            None => format!("error: {self}"),
        }
    }
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
