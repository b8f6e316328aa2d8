//! Named signals of equal length.

use crate::error::{Error, Result};

/// A trace: named `f64` signals, all of the same length, sampled at `t = 0, 1, ..., N-1`.
///
/// ```
/// let trace = stl::Trace::new()
///     .with("x", vec![0.0, 1.0, 2.0]).unwrap()
///     .with("y", vec![1.0, 1.0, 1.0]).unwrap();
/// assert_eq!(trace.len(), 3);
/// assert!(trace.with("z", vec![1.0]).is_err()); // wrong length
/// ```
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trace {
    names: Vec<String>,
    columns: Vec<Vec<f64>>,
}

/// `Ok` when `name` is not among `names`: every signal of a trace, and every column a monitor
/// binds, has a name of its own.
pub(crate) fn check_new_name<S: AsRef<str>>(names: &[S], name: &str) -> Result<()> {
    match names.iter().any(|n| n.as_ref() == name) {
        true => Err(Error::DuplicateSignal { name: name.to_owned() }),
        false => Ok(()),
    }
}

impl Trace {
    /// An empty trace.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a signal; every signal must have the same length and a distinct name.
    pub fn push(&mut self, name: impl Into<String>, values: Vec<f64>) -> Result<()> {
        let name = name.into();
        check_new_name(&self.names, &name)?;
        if let Some(first) = self.columns.first() {
            if first.len() != values.len() {
                return Err(Error::LengthMismatch {
                    name,
                    len: values.len(),
                    expected: first.len(),
                });
            }
        }
        self.names.push(name);
        self.columns.push(values);
        Ok(())
    }

    /// [`push`](Self::push) as a builder.
    pub fn with(mut self, name: impl Into<String>, values: Vec<f64>) -> Result<Self> {
        self.push(name, values)?;
        Ok(self)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// Whether the trace has no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Signal names, in the order they were added.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// One signal by name.
    pub fn signal(&self, name: &str) -> Option<&[f64]> {
        self.names.iter().position(|n| n == name).map(|k| self.columns[k].as_slice())
    }

    /// All signals as slices, in the order of [`names`](Self::names).
    pub fn columns(&self) -> Vec<&[f64]> {
        self.columns.iter().map(Vec::as_slice).collect()
    }
}
