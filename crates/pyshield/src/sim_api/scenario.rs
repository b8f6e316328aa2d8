//! `Scenario`: a validated scenario file or preset, with its parts for Python.

use std::collections::BTreeMap;
use std::sync::Arc;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use shield::Shape;

use super::pair;
use crate::errors::Result;

/// A validated scenario: world, agent, targets, reward, STL spec and horizon.
#[pyclass(module = "pyshield._pyshield", frozen)]
pub(crate) struct Scenario {
    pub(crate) inner: Arc<sim::Scenario>,
}

#[pymethods]
impl Scenario {
    /// A preset name (`'case1'`, `'case2'`) or the path of a TOML scenario file.
    #[staticmethod]
    fn load(name_or_path: &str) -> Result<Scenario> {
        Ok(Scenario { inner: Arc::new(sim::Scenario::load(name_or_path)?) })
    }

    /// A scenario from TOML text; `origin` names it in error messages.
    #[staticmethod]
    #[pyo3(signature = (text, origin = "<string>", name = "custom"))]
    fn from_toml(text: &str, origin: &str, name: &str) -> Result<Scenario> {
        Ok(Scenario { inner: Arc::new(sim::Scenario::from_toml(text, origin, name)?) })
    }

    /// Names of the built-in presets.
    #[staticmethod]
    fn presets() -> Vec<&'static str> {
        sim::scenario::PRESETS.iter().map(|(n, _)| *n).collect()
    }

    /// Its name.
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }

    /// Steps per episode.
    #[getter]
    fn horizon(&self) -> u32 {
        self.inner.horizon
    }

    /// The STL specification's text.
    #[getter]
    fn spec(&self) -> &str {
        &self.inner.spec_text
    }

    /// Input bound (m per step).
    #[getter]
    fn u_max(&self) -> f64 {
        self.inner.u_max
    }

    /// Disturbance bound (m per step).
    #[getter]
    fn d_max(&self) -> f64 {
        self.inner.d_max
    }

    /// World corners `((x_min, y_min), (x_max, y_max))`.
    #[getter]
    fn world(&self) -> ((f64, f64), (f64, f64)) {
        (pair(self.inner.world_min), pair(self.inner.world_max))
    }

    /// The reward's goal: `(centre, radius)`.
    #[getter]
    fn goal(&self) -> ((f64, f64), f64) {
        (pair(self.inner.reward.centre), self.inner.reward.radius)
    }

    /// Reward per step inside the goal and penalty per metre outside it.
    #[getter]
    fn reward_terms(&self) -> (f64, f64) {
        (self.inner.reward.inside, self.inner.reward.distance_weight)
    }

    /// Target names, in observation order.
    #[getter]
    fn target_names(&self) -> Vec<String> {
        self.inner.targets.iter().map(|t| t.region.name.clone()).collect()
    }

    /// One dict per target: `name`, `v_max` and `radius` (a disc) or `half` (a box).
    #[getter]
    fn targets<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for t in &self.inner.targets {
            let d = PyDict::new(py);
            d.set_item("name", &t.region.name)?;
            d.set_item("v_max", t.region.v_max)?;
            match t.region.shape {
                Shape::Disc { radius } => d.set_item("radius", radius)?,
                Shape::Box { half } => d.set_item("half", pair(half))?,
                Shape::Rounded { half, radius } => {
                    d.set_item("half", pair(half))?;
                    d.set_item("radius", radius)?
                }
            }
            out.append(d)?;
        }
        Ok(out)
    }

    /// Values per observation: agent `x, y`; per target `x, y, vx, vy`; time left.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.inner.obs_dim()
    }

    /// The shield's parameters of the `[shield]` table: `gamma`, `k_slack`, `margin`,
    /// `qp_margin`.
    #[getter]
    fn shield_params(&self) -> BTreeMap<&'static str, f64> {
        let c = &self.inner.shield;
        BTreeMap::from([
            ("gamma", c.gamma),
            ("k_slack", c.k_slack),
            ("margin", c.margin),
            ("qp_margin", c.qp_margin),
        ])
    }

    /// The same scenario with the given shield parameters replaced (the others kept).
    #[pyo3(signature = (*, gamma = None, k_slack = None, margin = None, qp_margin = None))]
    fn with_shield(
        &self,
        gamma: Option<f64>,
        k_slack: Option<f64>,
        margin: Option<f64>,
        qp_margin: Option<f64>,
    ) -> Result<Scenario> {
        let c = self.inner.shield;
        let config = shield::Config {
            gamma: gamma.unwrap_or(c.gamma),
            k_slack: k_slack.unwrap_or(c.k_slack),
            margin: margin.unwrap_or(c.margin),
            qp_margin: qp_margin.unwrap_or(c.qp_margin),
            ..c
        };
        Ok(Scenario { inner: Arc::new(self.inner.with_shield(config)?) })
    }

    fn __repr__(&self) -> String {
        format!("Scenario('{}', horizon={})", self.inner.name, self.inner.horizon)
    }
}
