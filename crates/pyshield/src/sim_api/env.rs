//! `Env`: one environment stepped from Python (the Gymnasium `Env` is built on it).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use sim::batch::observe;
use sim::mcap_log::McapLog;

use super::{Scenario, stats_dict};
use crate::arrays::point;
use crate::errors::{Failure, Result};
use crate::shield_api::{parse_mode, report_dict, vec2};

/// Observation, reward, whether the horizon was reached, info.
type StepOut<'py> = (Bound<'py, PyArray1<f64>>, f64, bool, Bound<'py, PyDict>);

/// One environment, stepped from Python (the Gymnasium `Env` is built on it).
#[pyclass(module = "pyshield._pyshield")]
pub(crate) struct Env {
    inner: sim::Env,
    names: Vec<String>,
    started: bool,
    done: bool,
    /// The MCAP log the finished episodes go to (`record_mcap`), with the episode in progress.
    log: Option<(McapLog, u64)>,
}

impl Drop for Env {
    /// A log not closed by `close()` is finished here, so that the file is complete.
    fn drop(&mut self) {
        if let Some((log, _)) = self.log.take() {
            let _ = log.finish();
        }
    }
}

impl Env {
    fn obs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let mut o = vec![0.0; self.inner.scenario().obs_dim()];
        observe(&self.inner, &mut o);
        PyArray1::from_vec(py, o)
    }
}

#[pymethods]
impl Env {
    #[new]
    #[pyo3(signature = (scenario, shield = "exact", record_mcap = None))]
    fn new(scenario: &Scenario, shield: &str, record_mcap: Option<PathBuf>) -> Result<Env> {
        let mut inner = sim::Env::new(Arc::clone(&scenario.inner), parse_mode(shield)?)?;
        let names = scenario.inner.targets.iter().map(|t| t.region.name.clone()).collect();
        let log = match record_mcap {
            Some(path) => {
                inner.set_recording(true);
                Some((McapLog::create(&path, &scenario.inner)?, 0))
            }
            None => None,
        };
        Ok(Env { inner, names, started: false, done: false, log })
    }

    /// Finishes the MCAP log (`record_mcap`), if any: every episode that reached its horizon
    /// is in it. Further episodes are not logged.
    fn close(&mut self) -> Result<()> {
        if let Some((log, _)) = self.log.take() {
            self.inner.set_recording(false);
            log.finish()?;
        }
        Ok(())
    }

    /// Starts episode `episode` of the run seeded with `seed` (RNG stream `(seed, 0,
    /// episode)`) and returns its first observation.
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: u64,
        episode: u64,
    ) -> Result<Bound<'py, PyArray1<f64>>> {
        self.inner.reset(seed, 0, episode)?;
        self.started = true;
        self.done = false;
        Ok(self.obs(py))
    }

    /// One step with the action `u` (m per step). Returns the observation, the reward,
    /// whether the horizon was reached, and an info dict (the shield's report; at the end of
    /// an episode also the STL monitor's verdict).
    fn step<'py>(&mut self, py: Python<'py>, u: &Bound<'py, PyAny>) -> PyResult<StepOut<'py>> {
        if !self.started {
            return Err(Failure::State("step() before reset()".into()).into());
        }
        if self.done {
            return Err(Failure::State(
                "the episode has reached its horizon: call reset() before stepping again".into(),
            )
            .into());
        }
        let u = point(u, "action")?;
        let (reward, done) = self.inner.step(u).map_err(Failure::Env)?;
        let info = match self.inner.last_report() {
            Some(r) => report_dict(py, r, &self.names)?,
            None => PyDict::new(py),
        };
        info.set_item("u", vec2(py, self.inner.executed()))?;
        info.set_item("u_rl", vec2(py, u))?;
        if done {
            self.done = true;
            let stats = self.inner.finish().map_err(Failure::Env)?;
            if let Some((log, episode)) = &mut self.log {
                let records = self.inner.records().unwrap_or_default();
                log.episode(self.inner.scenario(), *episode, records, &AtomicBool::new(false))
                    .map_err(Failure::Log)?;
                *episode += 1;
            }
            info.set_item("satisfied", stats.satisfied)?;
            info.set_item("robustness", stats.robustness)?;
            info.set_item("episode_stats", stats_dict(py, &stats)?)?;
        }
        Ok((self.obs(py), reward, done, info))
    }

    /// The current observation.
    fn observation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.obs(py)
    }

    /// Current time (steps since the reset).
    #[getter]
    fn t(&self) -> u32 {
        self.inner.t()
    }

    /// The barrier value at the last step (at the start state after a reset).
    #[getter]
    fn barrier(&self) -> f64 {
        self.inner.barrier()
    }

    /// Agent positions of the episode so far, shape `(t + 1, 2)`.
    fn agent_trace<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let flat: Vec<f64> = self.inner.agent_trace().iter().flat_map(|p| [p.x, p.y]).collect();
        let n = flat.len() / 2;
        PyArray1::from_vec(py, flat).reshape([n, 2])
    }

    /// Region centres now, shape `(targets, 2)`.
    fn centres<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let flat: Vec<f64> =
            self.inner.targets().iter().flat_map(|t| [t.position.x, t.position.y]).collect();
        let n = flat.len() / 2;
        PyArray1::from_vec(py, flat).reshape([n, 2])
    }
}
