//! Scenarios, one environment, a batch of environments stepped in Rust, and rollouts: one
//! module each, and here what they share.

mod actor;
mod batch;
mod env;
mod rollouts;
mod scenario;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use shield::Vec2;
use sim::EpisodeStats;
use sim::metrics::Stat;

pub(crate) use actor::Actor;
pub(crate) use batch::BatchCore;
pub(crate) use env::Env;
pub(crate) use rollouts::{merge_summaries, rollout};
pub(crate) use scenario::Scenario;

/// The point `(x, y)` as a tuple.
pub(super) fn pair(v: Vec2) -> (f64, f64) {
    (v.x, v.y)
}

/// Episode statistics as a dict.
pub(super) fn stats_dict<'py>(py: Python<'py>, s: &EpisodeStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (key, value) in s.fields() {
        match value {
            Stat::Bool(b) => d.set_item(key, b)?,
            Stat::Real(x) => d.set_item(key, x)?,
            Stat::Int(n) => d.set_item(key, n)?,
            Stat::Count(n) => d.set_item(key, n)?,
        }
    }
    Ok(d)
}
