//! The crate's error type.

use stl::Span;

/// The parameter an [`Error::InvalidParameter`] is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Parameter {
    /// `Config::u_max`.
    UMax,
    /// `Config::d_max`.
    DMax,
    /// `Config::gamma`.
    Gamma,
    /// `Config::k_slack`.
    KSlack,
    /// `Config::margin`.
    Margin,
    /// `Config::qp_margin`.
    QpMargin,
    /// `Config::origin`.
    Origin,
    /// The name of region `i` of the table.
    Name(usize),
    /// The shape of region `i` of the table.
    Shape(usize),
    /// The speed bound `v_max` of region `i` of the table.
    Speed(usize),
    /// The motion envelope of region `i` of the table.
    Envelope(usize),
}

impl Parameter {
    /// Its key in a configuration (`None` for a region's).
    pub fn key(self) -> Option<&'static str> {
        Some(match self {
            Parameter::UMax => "u_max",
            Parameter::DMax => "d_max",
            Parameter::Gamma => "gamma",
            Parameter::KSlack => "k_slack",
            Parameter::Margin => "margin",
            Parameter::QpMargin => "qp_margin",
            Parameter::Origin => "origin",
            Parameter::Name(_)
            | Parameter::Shape(_)
            | Parameter::Speed(_)
            | Parameter::Envelope(_) => return None,
        })
    }
}

/// Everything that can go wrong when building or running a shield.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A conjunct of the specification is outside the enforceable fragment.
    #[error("cannot enforce '{formula}': {reason}")]
    Unsupported {
        /// The sub-formula, printed.
        formula: String,
        /// Where it is in the specification text.
        span: Span,
        /// Why, and what would be accepted.
        reason: String,
    },
    /// The specification names a region the table does not have.
    #[error("unknown region '{name}'{}", match suggestion { Some(s) => format!(" (did you mean '{s}'?)"), None => String::new() })]
    UnknownRegion {
        /// The name.
        name: String,
        /// Where the specification names it.
        span: Span,
        /// The closest known name, if it looks like a typo.
        suggestion: Option<String>,
    },
    /// A configuration or region parameter is out of range.
    #[error("invalid {what}: {reason}")]
    InvalidParameter {
        /// Which parameter, as data (a scenario file maps it to the value's place).
        parameter: Parameter,
        /// Which parameter, in words.
        what: String,
        /// What is wrong with it.
        reason: String,
    },
    /// An input (state, action, target position) is NaN or infinite.
    #[error("non-finite {what}: {value}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// The offending value.
        value: f64,
    },
    /// Wrong number of target states.
    #[error("expected {expected} target states (one per region), got {got}")]
    TargetCount {
        /// Regions in the shield.
        expected: usize,
        /// Targets given.
        got: usize,
    },
    /// No feasible initial state was found.
    #[error("no feasible start found in {draws} draws: {hint}")]
    InfeasibleStart {
        /// Draws made.
        draws: usize,
        /// What to change.
        hint: String,
    },
    /// A region's centre given outside its motion envelope.
    #[error(
        "region '{region}' is at ({}, {}) at t = {t}, outside its envelope ({envelope}): the \
         proof assumes it never leaves it",
        position.0,
        position.1
    )]
    OutsideEnvelope {
        /// The region.
        region: String,
        /// Where it was given.
        position: (f64, f64),
        /// When.
        t: i64,
        /// The envelope, in words.
        envelope: String,
    },
    /// A given start from which the run cannot begin as asked.
    #[error("start: {reason}")]
    StartRefused {
        /// Why, and where the start was given.
        reason: String,
    },
    /// The QP solver did not report a solution.
    #[error("QP solver failed: {status}")]
    Solver {
        /// Clarabel's status.
        status: String,
    },
    /// The exact shield's proof does not cover the specification, and the run asked for a
    /// proven guarantee.
    #[error(
        "the exact shield cannot guarantee this task: {}. Ask for best effort (guarantee = \"best-effort\") to run it anyway",
        limitations.iter().map(|l| l.reason.as_str()).collect::<Vec<_>>().join("; ")
    )]
    Unproven {
        /// Every condition it breaks.
        limitations: Vec<crate::guarantee::Limitation>,
    },
    /// A method that needs a reset was called before one.
    #[error("the shield has not been reset")]
    NotReset,
    /// A step at a time before the last one the shield saw.
    #[error(
        "t = {t} is before the last step's t = {last}: the shield steps forward in time \
         (reset it to start over)"
    )]
    TimeWentBack {
        /// The time given.
        t: i64,
        /// The last time the shield saw.
        last: i64,
    },
}

impl Error {
    /// Where in the specification text the error is, when it is about a part of it.
    pub fn span(&self) -> Option<Span> {
        match self {
            Error::Unsupported { span, .. } | Error::UnknownRegion { span, .. } => Some(*span),
            _ => None,
        }
    }
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Checks that `value` is finite.
pub(crate) fn finite(what: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() { Ok(value) } else { Err(Error::NonFinite { what, value }) }
}
