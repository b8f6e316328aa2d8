//! Python bindings of the STL shield: the native module `pyshield._pyshield` behind the
//! `pyshield` package (which adds the Gymnasium environments and the Stable-Baselines3
//! adapter in Python).
//!
//! Every Rust error becomes an exception of `pyshield._errors` (module `errors`); no panic
//! reaches Python.

mod arrays;
mod errors;
mod formula;
mod shield_api;
mod sim_api;

use pyo3::prelude::*;

/// The native module behind the `pyshield` package.
#[pymodule]
fn _pyshield(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // The simulator's bounds on counts, for the Python side to check against.
    m.add("MAX_THREADS", sim::MAX_THREADS)?;
    m.add("MAX_EPISODES", sim::MAX_EPISODES)?;
    m.add("MAX_ENVS", sim::MAX_ENVS)?;
    // The names Python accepts for the shield modes and the built-in policies.
    m.add("SHIELD_MODES", pyo3::types::PyTuple::new(m.py(), shield::Mode::ALL.map(|m| m.name()))?)?;
    m.add("POLICIES", pyo3::types::PyTuple::new(m.py(), sim::Policy::ALL.map(|p| p.name()))?)?;
    // The names of an episode's statistics (the keys of `info["episode_stats"]`).
    m.add("EPISODE_KEYS", pyo3::types::PyTuple::new(m.py(), sim::EpisodeStats::keys())?)?;
    m.add_function(wrap_pyfunction!(formula::parse, m)?)?;
    m.add_class::<formula::Formula>()?;
    m.add_class::<formula::Verdict>()?;
    m.add_class::<formula::OnlineMonitor>()?;
    m.add_class::<shield_api::Shield>()?;
    m.add_class::<sim_api::Scenario>()?;
    m.add_class::<sim_api::Env>()?;
    m.add_class::<sim_api::BatchCore>()?;
    m.add_class::<sim_api::Actor>()?;
    m.add("OBS_LAYOUT", sim::actor::OBS_LAYOUT)?;
    m.add_function(wrap_pyfunction!(sim_api::rollout, m)?)?;
    m.add_function(wrap_pyfunction!(sim_api::merge_summaries, m)?)?;
    Ok(())
}
