//! Reading a trace from CSV: a header of signal names, one row per sample.
//!
//! A column named `t` (or another name given to [`read_timed`]), if present, holds the time
//! stamps: [`read`] ignores it, [`read_timed`] returns it (strictly increasing). Every other cell must be
//! a finite number. Errors name the file, the line and the column.

use std::path::{Path, PathBuf};

use stl::Trace;

/// A trace file that could not be read.
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    /// The file could not be opened or read.
    #[error("{}: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        error: std::io::Error,
    },
    /// The file is not valid CSV (ragged rows, bad UTF-8, ...).
    #[error("{}:{line}: {message}", path.display())]
    Malformed {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// What is wrong.
        message: String,
    },
    /// A cell that is not a finite number.
    #[error("{}:{line}:{column}: {problem} in column '{name}'", path.display())]
    BadCell {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// 1-based column.
        column: usize,
        /// The column's header.
        name: String,
        /// What is wrong with the cell.
        problem: String,
    },
    /// A header problem: empty, no signal column, a repeated name.
    #[error("{}:1: {message}", path.display())]
    Header {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// Reads the CSV trace at `path` (a `t` column is skipped, whatever it holds).
pub fn read(path: &Path) -> Result<Trace, CsvError> {
    let file =
        std::fs::File::open(path).map_err(|error| CsvError::Io { path: path.to_owned(), error })?;
    from_reader(file, path)
}

/// Reads the CSV trace at `path`, with the column `time` (if the file has it) as the samples'
/// time stamps rather than a signal.
pub fn read_timed(path: &Path, time: &str) -> Result<(Trace, Option<Vec<f64>>), CsvError> {
    let file =
        std::fs::File::open(path).map_err(|error| CsvError::Io { path: path.to_owned(), error })?;
    from_reader_timed(file, path, time)
}

/// Reads a CSV trace from `reader`; `path` is only used in messages.
pub fn from_reader(reader: impl std::io::Read, path: &Path) -> Result<Trace, CsvError> {
    Ok(parse(reader, path, "t", false)?.0)
}

/// [`from_reader`] with the column named `time` as time stamps (finite, strictly increasing),
/// returned apart.
pub fn from_reader_timed(
    reader: impl std::io::Read,
    path: &Path,
    time: &str,
) -> Result<(Trace, Option<Vec<f64>>), CsvError> {
    parse(reader, path, time, true)
}

/// The trace, and the time column's stamps when `stamped` (else the column is skipped).
fn parse(
    reader: impl std::io::Read,
    path: &Path,
    time: &str,
    stamped: bool,
) -> Result<(Trace, Option<Vec<f64>>), CsvError> {
    let malformed = |e: csv::Error| {
        let line = e.position().map_or(1, csv::Position::line);
        let message = match e.kind() {
            csv::ErrorKind::UnequalLengths { expected_len, len, .. } => {
                format!("row has {len} fields, but the header has {expected_len}")
            }
            csv::ErrorKind::Utf8 { .. } => "not valid UTF-8".to_owned(),
            csv::ErrorKind::Io(err) => err.to_string(),
            _ => e.to_string(),
        };
        CsvError::Malformed { path: path.to_owned(), line, message }
    };
    let header_error = |message: String| CsvError::Header { path: path.to_owned(), message };

    let mut rdr = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(reader);
    let headers: Vec<String> =
        rdr.headers().map_err(malformed)?.iter().map(str::to_owned).collect();
    if headers.iter().all(String::is_empty) {
        return Err(header_error("no header: the first line must name the signals".into()));
    }
    let stamps = headers.iter().position(|h| h == time);
    let keep: Vec<usize> = (0..headers.len()).filter(|&k| Some(k) != stamps).collect();
    if keep.is_empty() {
        return Err(header_error(format!("no signal columns (only '{time}')")));
    }
    for (i, &k) in keep.iter().enumerate() {
        if headers[k].is_empty() {
            return Err(header_error(format!("column {} has an empty name", k + 1)));
        }
        if keep[..i].iter().any(|&j| headers[j] == headers[k]) {
            return Err(header_error(format!("column '{}' appears twice", headers[k])));
        }
    }

    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); keep.len()];
    let mut times = Vec::new();
    let mut record = csv::StringRecord::new();
    while rdr.read_record(&mut record).map_err(malformed)? {
        let line = record.position().map_or(0, csv::Position::line);
        let wanted = columns.iter_mut().zip(&keep).map(|(c, &k)| (c, k));
        let stamp = stamps.filter(|_| stamped).map(|k| (&mut times, k));
        for (col, k) in wanted.chain(stamp) {
            let cell = record.get(k).unwrap_or("");
            let bad = |problem: String| CsvError::BadCell {
                path: path.to_owned(),
                line,
                column: k + 1,
                name: headers[k].clone(),
                problem,
            };
            let value: f64 = cell.parse().map_err(|_| bad(format!("'{cell}' is not a number")))?;
            if !value.is_finite() {
                return Err(bad(format!("'{cell}' is not a finite number")));
            }
            if Some(k) == stamps && col.last().is_some_and(|&prev| value <= prev) {
                return Err(bad(format!("time {cell} does not come after the one before")));
            }
            col.push(value);
        }
    }

    let mut trace = Trace::new();
    for (col, &k) in columns.into_iter().zip(&keep) {
        // Names are distinct and lengths equal by construction.
        trace.push(headers[k].clone(), col).map_err(|e| header_error(e.to_string()))?;
    }
    Ok((trace, stamps.filter(|_| stamped).map(|_| times)))
}
