#![doc = include_str!("../README.md")]
#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod ast;
mod diagnostic;
mod display;
mod error;
mod monitor;
pub mod parser;
mod pastify;
mod span;
mod trace;

pub use ast::{Formula, FormulaKind};
pub use diagnostic::{line_column, render};
pub use error::{Error, Result};
pub use monitor::{DenseSignal, Mode, Monitor, OnlineMonitor, Verdict};
pub use parser::{
    MAX_DEPTH, MAX_PARENS, ParseError, ParseErrorKind, ParseOptions, TimeUnit, is_signal_name,
    parse, parse_bytes, parse_with,
};
pub use span::Span;
pub use trace::Trace;
