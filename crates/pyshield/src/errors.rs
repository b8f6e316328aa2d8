//! Every Rust error, mapped to one exception of `pyshield._errors` in one exhaustive `match`:
//! a new error variant in a core crate does not compile here until it has its exception.

use pyo3::prelude::*;
use shield::Error as ShieldError;
use sim::batch::BatchError;
use sim::{EnvError, RolloutError, ScenarioError};

/// Why a call failed, before it becomes a Python exception.
#[derive(Debug)]
pub(crate) enum Failure {
    /// A formula text that does not parse, with the text for the caret diagnostic.
    Syntax { error: stl::ParseError, source: String },
    /// Evaluating a formula.
    Stl(stl::Error),
    /// Building or running a shield.
    Shield(ShieldError),
    /// A scenario file.
    Scenario(ScenarioError),
    /// An environment.
    Env(EnvError),
    /// A batch of environments.
    Batch(BatchError),
    /// A rollout.
    Rollout(RolloutError),
    /// A caller's array or value (shape, dtype, NaN).
    Input(String),
    /// A parameter out of range.
    Parameter(String),
    /// A call in the wrong state.
    State(String),
    /// Writing an MCAP log.
    Log(sim::mcap_log::LogError),
    /// A policy file that cannot be used.
    PolicyFile(sim::PolicyFileError),
}

pub(crate) type Result<T, E = Failure> = std::result::Result<T, E>;

impl From<sim::mcap_log::LogError> for Failure {
    fn from(e: sim::mcap_log::LogError) -> Failure {
        Failure::Log(e)
    }
}

impl From<stl::Error> for Failure {
    fn from(e: stl::Error) -> Self {
        Failure::Stl(e)
    }
}
impl From<ShieldError> for Failure {
    fn from(e: ShieldError) -> Self {
        Failure::Shield(e)
    }
}
impl From<ScenarioError> for Failure {
    fn from(e: ScenarioError) -> Self {
        Failure::Scenario(e)
    }
}
impl From<EnvError> for Failure {
    fn from(e: EnvError) -> Self {
        Failure::Env(e)
    }
}
impl From<BatchError> for Failure {
    fn from(e: BatchError) -> Self {
        Failure::Batch(e)
    }
}
impl From<RolloutError> for Failure {
    fn from(e: RolloutError) -> Self {
        Failure::Rollout(e)
    }
}

/// An exception class of `pyshield._errors`, its message and its attributes.
struct Raise {
    class: &'static str,
    message: String,
    attrs: Vec<(&'static str, Attr)>,
}

enum Attr {
    Int(Option<usize>),
    Str(String),
    List(Vec<String>),
}

impl Raise {
    fn new(class: &'static str, message: impl Into<String>) -> Raise {
        Raise { class, message: message.into(), attrs: Vec::new() }
    }

    fn with(mut self, name: &'static str, value: Attr) -> Raise {
        self.attrs.push((name, value));
        self
    }

    fn into_err(self, py: Python<'_>) -> PyResult<PyErr> {
        let module = py.import("pyshield._errors")?;
        let class = module.getattr(self.class)?;
        let exc = class.call1((self.message,))?;
        for (name, value) in self.attrs {
            match value {
                Attr::Int(v) => exc.setattr(name, v)?,
                Attr::Str(v) => exc.setattr(name, v)?,
                Attr::List(v) => exc.setattr(name, v)?,
            }
        }
        Ok(PyErr::from_value(exc))
    }
}

/// Character index of byte `offset` in `text` (Python indexes strings by code point).
fn char_index(text: &str, offset: usize) -> usize {
    let mut off = offset.min(text.len());
    while !text.is_char_boundary(off) {
        off -= 1;
    }
    text[..off].chars().count()
}

fn shield_error(e: ShieldError) -> Raise {
    let message = e.to_string();
    match e {
        ShieldError::Unsupported { span, .. } | ShieldError::UnknownRegion { span, .. } => {
            Raise::new("SpecError", message)
                .with("start", Attr::Int(Some(span.start)))
                .with("end", Attr::Int(Some(span.end)))
        }
        ShieldError::Unproven { limitations } => Raise::new("SpecError", message)
            .with("start", Attr::Int(None))
            .with("end", Attr::Int(None))
            .with("limitations", Attr::List(limitations.into_iter().map(|l| l.reason).collect())),
        ShieldError::InvalidParameter { .. } => Raise::new("ParameterError", message),
        ShieldError::NonFinite { .. }
        | ShieldError::TargetCount { .. }
        | ShieldError::OutsideEnvelope { .. } => Raise::new("InputError", message),
        ShieldError::InfeasibleStart { .. } | ShieldError::StartRefused { .. } => {
            Raise::new("InfeasibleStartError", message)
        }
        ShieldError::Solver { .. } => Raise::new("SolverError", message),
        ShieldError::NotReset | ShieldError::TimeWentBack { .. } => {
            Raise::new("StateError", message)
        }
    }
}

fn stl_error(e: stl::Error) -> Raise {
    let message = e.to_string();
    match e {
        stl::Error::Finished => Raise::new("StateError", message),
        stl::Error::Parse(_)
        | stl::Error::UnknownSignal { .. }
        | stl::Error::DuplicateSignal { .. }
        | stl::Error::LengthMismatch { .. }
        | stl::Error::NonFiniteSample { .. }
        | stl::Error::TraceTooShort { .. }
        | stl::Error::TimeOutOfRange { .. }
        | stl::Error::Overflow { .. }
        | stl::Error::DenseOverflow { .. }
        | stl::Error::SampleWidth { .. }
        | stl::Error::Unbounded { .. }
        | stl::Error::TooLarge { .. }
        | stl::Error::Pastify { .. }
        | stl::Error::Dense { .. } => Raise::new("STLError", message),
    }
}

fn env_error(e: EnvError) -> Raise {
    match e {
        EnvError::Shield(e) => shield_error(e),
        EnvError::Monitor(e) => stl_error(e),
    }
}

/// Prefixes the message with where it happened.
fn context(mut r: Raise, prefix: String) -> Raise {
    r.message = format!("{prefix}: {}", r.message);
    r
}

impl Failure {
    fn raise(self) -> Raise {
        match self {
            Failure::Syntax { error, source } => {
                let start = char_index(&source, error.span.start);
                let end = char_index(&source, error.span.end);
                let (line, column) = stl::line_column(&source, error.span.start);
                let reason = error.to_string();
                Raise::new("STLSyntaxError", error.render(&source))
                    .with("source", Attr::Str(source))
                    .with("start", Attr::Int(Some(start)))
                    .with("end", Attr::Int(Some(end)))
                    .with("line", Attr::Int(Some(line)))
                    .with("column", Attr::Int(Some(column)))
                    .with("reason", Attr::Str(reason))
                    .with(
                        "expected",
                        Attr::List(error.expected.iter().map(|s| (*s).to_owned()).collect()),
                    )
            }
            Failure::Stl(e) => stl_error(e),
            Failure::Shield(e) => shield_error(e),
            Failure::Scenario(e) => {
                let message = e.to_string();
                Raise::new("ScenarioError", message)
                    .with("origin", Attr::Str(e.origin))
                    .with("line", Attr::Int(Some(e.line)))
                    .with("column", Attr::Int(Some(e.column)))
            }
            Failure::Env(e) => env_error(e),
            Failure::Batch(e) => match e {
                BatchError::Env { index, error } => {
                    context(env_error(error), format!("environment {index}"))
                }
                BatchError::Shape { .. } => Raise::new("InputError", e.to_string()),
                BatchError::Pool(_) | BatchError::Count(_) => {
                    Raise::new("ParameterError", e.to_string())
                }
            },
            Failure::Rollout(e) => match e {
                RolloutError::Env { episode, error } => {
                    context(env_error(error), format!("episode {episode}"))
                }
                RolloutError::Pool(_) | RolloutError::Count(_) => {
                    Raise::new("ParameterError", e.to_string())
                }
                RolloutError::Records(_) => Raise::new("PyShieldError", e.to_string()),
                RolloutError::Noise(_) | RolloutError::Range(_) => {
                    Raise::new("ParameterError", e.to_string())
                }
                RolloutError::Policy(error) => Raise::new("PolicyFileError", error.to_string())
                    .with("path", Attr::Str(String::new()))
                    .with("reason", Attr::Str(error.to_string())),
            },
            Failure::Input(m) => Raise::new("InputError", m),
            Failure::Parameter(m) => Raise::new("ParameterError", m),
            Failure::State(m) => Raise::new("StateError", m),
            Failure::Log(e) => Raise::new("PyShieldError", format!("MCAP log: {e}")),
            Failure::PolicyFile(e) => Raise::new("PolicyFileError", e.to_string())
                .with("path", Attr::Str(e.path.display().to_string()))
                .with("reason", Attr::Str(e.error.to_string())),
        }
    }
}

impl From<Failure> for PyErr {
    fn from(f: Failure) -> PyErr {
        let raise = f.raise();
        Python::attach(|py| {
            let message = raise.message.clone();
            // Only if `pyshield._errors` itself cannot be imported (a broken install).
            raise.into_err(py).unwrap_or_else(|e| {
                let err = pyo3::exceptions::PyRuntimeError::new_err(message);
                err.set_cause(py, Some(e));
                err
            })
        })
    }
}
