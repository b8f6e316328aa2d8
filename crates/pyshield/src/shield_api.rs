//! `Shield`: the safety filter alone, for a user's own environment.

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyMapping};
use shield::{Config, Engagement, Mode, QpSolver, Region, Shape, TargetState, Vec2};

use crate::arrays::{point, points, str_items};
use crate::errors::{Failure, Result};
use crate::formula::Formula;

/// A shield mode from its name.
pub(crate) fn parse_mode(name: &str) -> Result<Mode> {
    name.parse().map_err(Failure::Parameter)
}

/// Reads `{name: {"radius": r} | {"half": (w, h)}, "v_max": v}` into the region table.
fn read_regions(regions: &Bound<'_, PyAny>) -> Result<Vec<Region>> {
    let map = regions.cast::<PyMapping>().map_err(|_| {
        Failure::Input(
            "regions: expected a mapping of names to {'radius': r} or {'half': (w, h)}, with \
             an optional 'v_max'"
                .into(),
        )
    })?;
    let mut out = Vec::new();
    for (name, value) in str_items(map, "regions")? {
        let spec = value.cast::<PyMapping>().map_err(|_| {
            Failure::Input(format!("region '{name}': expected a mapping such as {{'radius': 0.5}}"))
        })?;
        let get = |k: &str| -> Result<Option<Bound<'_, PyAny>>> {
            match spec.contains(k) {
                Ok(true) => spec
                    .get_item(k)
                    .map(Some)
                    .map_err(|e| Failure::Input(format!("region '{name}': {e}"))),
                Ok(false) => Ok(None),
                Err(e) => Err(Failure::Input(format!("region '{name}': {e}"))),
            }
        };
        let number = |v: Bound<'_, PyAny>, k: &str| -> Result<f64> {
            v.extract::<f64>()
                .map_err(|_| Failure::Input(format!("region '{name}': '{k}' must be a number")))
        };
        for k in spec.keys().map_err(|e| Failure::Input(format!("region '{name}': {e}")))? {
            let k: String = k.extract().unwrap_or_default();
            if !matches!(k.as_str(), "radius" | "half" | "v_max" | "envelope") {
                return Err(Failure::Input(format!(
                    "region '{name}': unknown key '{k}' (expected 'radius' or 'half', \
                     'v_max' and 'envelope')"
                )));
            }
        }
        let shape = match (get("radius")?, get("half")?) {
            (Some(r), None) => Shape::Disc { radius: number(r, "radius")? },
            (None, Some(h)) => Shape::Box { half: point(&h, &format!("region '{name}': half"))? },
            _ => {
                return Err(Failure::Input(format!(
                    "region '{name}': give exactly one of 'radius' (a disc) or 'half' (a box's \
                     half extents)"
                )));
            }
        };
        let v_max = match get("v_max")? {
            Some(v) => number(v, "v_max")?,
            None => 0.0,
        };
        let envelope = match get("envelope")? {
            Some(e) => Some(envelope(&e, &format!("region '{name}': envelope"))?),
            None => None,
        };
        out.push(Region { name, shape, v_max, envelope });
    }
    Ok(out)
}

/// A motion envelope from its mapping: `{"type": "segment", "from": [x, y], "to": [x, y]}`,
/// `{"type": "box", "min": [x, y], "max": [x, y]}` or `{"type": "polygon", "points": [[x, y],
/// ...]}` (checked by the shield: convex, with an area, ...).
fn envelope(obj: &Bound<'_, PyAny>, what: &str) -> Result<shield::Envelope> {
    let map = obj.cast::<PyMapping>().map_err(|_| {
        Failure::Input(format!(
            "{what}: expected a mapping such as {{'type': 'segment', 'from': [0, 0], 'to': [1, 0]}}"
        ))
    })?;
    let item = |k: &str| -> Result<Bound<'_, PyAny>> {
        map.get_item(k).map_err(|_| Failure::Input(format!("{what}: missing '{k}'")))
    };
    let kind: String = item("type")?
        .extract()
        .map_err(|_| Failure::Input(format!("{what}: 'type' must be a string")))?;
    let expect = |keys: &[&str]| -> Result<()> {
        for k in map.keys().map_err(|e| Failure::Input(format!("{what}: {e}")))? {
            let k: String = k.extract().unwrap_or_default();
            if k != "type" && !keys.contains(&k.as_str()) {
                return Err(Failure::Input(format!(
                    "{what}: unknown key '{k}' for a {kind} (expected {})",
                    keys.iter().map(|k| format!("'{k}'")).collect::<Vec<_>>().join(", ")
                )));
            }
        }
        Ok(())
    };
    let p = |k: &str| -> Result<shield::Vec2> { point(&item(k)?, &format!("{what}: {k}")) };
    Ok(match kind.as_str() {
        "segment" => {
            expect(&["from", "to"])?;
            shield::Envelope::Segment { from: p("from")?, to: p("to")? }
        }
        "box" => {
            expect(&["min", "max"])?;
            shield::Envelope::Box { min: p("min")?, max: p("max")? }
        }
        "polygon" => {
            expect(&["points"])?;
            let pts = item("points")?;
            let n =
                pts.len().map_err(|_| Failure::Input(format!("{what}: points must be a list")))?;
            shield::Envelope::Polygon { points: points(&pts, n, &format!("{what}: points"))? }
        }
        other => {
            return Err(Failure::Input(format!(
                "{what}: unknown type '{other}' (expected 'segment', 'box' or 'polygon')"
            )));
        }
    })
}

/// The STL shield as a filter: `reset` at the start of an episode, then `filter` every step.
#[pyclass(module = "pyshield._pyshield")]
pub(crate) struct Shield {
    inner: shield::Shield,
    names: Vec<String>,
}

/// A point as a numpy array.
pub(crate) fn vec2<'py>(py: Python<'py>, v: Vec2) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, vec![v.x, v.y])
}

/// The report of one step as a dict.
pub(crate) fn report_dict<'py>(
    py: Python<'py>,
    r: &shield::Report,
    names: &[String],
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("u_cbf", vec2(py, r.u_cbf))?;
    d.set_item("barrier", r.barrier)?;
    d.set_item("slack", r.slack)?;
    d.set_item("intervened", r.intervened)?;
    d.set_item("feasible", r.feasible)?;
    match &r.event {
        Some(e) => {
            let ev = PyDict::new(py);
            ev.set_item("task", e.task)?;
            ev.set_item("region", names.get(e.region).map_or("", String::as_str))?;
            ev.set_item("release", e.release)?;
            ev.set_item("deadline", e.deadline)?;
            ev.set_item("engagement", e.engagement.name())?;
            if let Engagement::Holding { until } = e.engagement {
                ev.set_item("hold_until", until)?;
            }
            d.set_item("deadline", e.deadline)?;
            d.set_item("event", ev)?;
        }
        None => {
            d.set_item("deadline", py.None())?;
            d.set_item("event", py.None())?;
        }
    }
    let hits = PyList::empty(py);
    for h in &r.hits {
        let hd = PyDict::new(py);
        hd.set_item("task", h.task)?;
        hd.set_item("region", names.get(h.region).map_or("", String::as_str))?;
        hd.set_item("t", h.t)?;
        hd.set_item("lateness", h.lateness)?;
        hd.set_item("completed", h.completed)?;
        hits.append(hd)?;
    }
    d.set_item("hits", hits)?;
    Ok(d)
}

#[pymethods]
impl Shield {
    #[new]
    #[pyo3(signature = (
        spec, regions, *, u_max, d_max, mode = "exact", gamma = 0.5, k_slack = 1e4,
        solver = "closed-form", margin = None, qp_margin = 0.0, guarantee = "proven",
        origin = None
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        spec: &Bound<'_, PyAny>,
        regions: &Bound<'_, PyAny>,
        u_max: f64,
        d_max: f64,
        mode: &str,
        gamma: f64,
        k_slack: f64,
        solver: &str,
        margin: Option<f64>,
        qp_margin: f64,
        guarantee: &str,
        origin: Option<(f64, f64)>,
    ) -> Result<Shield> {
        let formula = match spec.cast::<Formula>() {
            Ok(f) => f.get().inner.clone(),
            Err(_) => {
                let text: String = spec
                    .extract()
                    .map_err(|_| Failure::Input("spec: give a Formula or a formula text".into()))?;
                Formula::parse(&text)?.inner
            }
        };
        let regions = read_regions(regions)?;
        let solver = match solver {
            "closed-form" | "closed_form" => QpSolver::ClosedForm,
            "clarabel" => QpSolver::Clarabel,
            other => {
                return Err(Failure::Parameter(format!(
                    "solver '{other}': expected 'closed-form' or 'clarabel'"
                )));
            }
        };
        let defaults = Config::new(u_max, d_max);
        let config = Config {
            mode: parse_mode(mode)?,
            gamma,
            k_slack,
            solver,
            margin: margin.unwrap_or(defaults.margin),
            qp_margin,
            guarantee: guarantee.parse().map_err(Failure::Parameter)?,
            origin: origin.map(|(x, y)| shield::Vec2::new(x, y)),
            ..defaults
        };
        let names = regions.iter().map(|r| r.name.clone()).collect();
        Ok(Shield { inner: shield::Shield::new(&formula, regions, config)?, names })
    }

    /// Region names, in the order targets are given.
    #[getter]
    fn region_names(&self) -> Vec<String> {
        self.names.clone()
    }

    /// The enforcement mode: one of `pyshield.SHIELD_MODES` ('exact', 'cbf-qp', 'none').
    #[getter]
    fn mode(&self) -> &'static str {
        self.inner.config().mode.name()
    }

    /// What this shield proves: with `mode="exact"`, 'proven', or 'best-effort' when it was
    /// asked for and the proof does not cover the specification (see `limitations`); 'none'
    /// for 'cbf-qp' and 'none', which prove nothing in discrete time.
    #[getter]
    fn guarantee(&self) -> &'static str {
        self.inner.guarantee()
    }

    /// The conditions of the exact shield's proof the specification breaks (as of the last
    /// reset); empty for a proven run.
    #[getter]
    fn limitations(&self) -> Vec<String> {
        self.inner.limitations().iter().map(|l| l.reason.clone()).collect()
    }

    /// The conjuncts the shield enforces, printed.
    #[getter]
    fn tasks(&self) -> Vec<String> {
        self.inner.tasks().iter().map(|t| t.text.clone()).collect()
    }

    /// The planned sequence of visits: one dict per event.
    #[getter]
    fn plan<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for e in self.inner.plan() {
            let d = PyDict::new(py);
            d.set_item("task", e.task)?;
            d.set_item("region", self.names.get(e.region()).map_or("", String::as_str))?;
            d.set_item("release", e.release)?;
            d.set_item("deadline", e.deadline)?;
            d.set_item("hold", e.hold)?;
            out.append(d)?;
        }
        Ok(out)
    }

    /// Starts an episode at time `t`: plans the visits and returns the barrier value (`>= 0`
    /// when the task can be guaranteed from here). `targets`: region centres, shape `(k, 2)`.
    #[pyo3(signature = (agent_xy, targets, t = 0))]
    fn reset(
        &mut self,
        agent_xy: &Bound<'_, PyAny>,
        targets: &Bound<'_, PyAny>,
        t: i64,
    ) -> Result<f64> {
        let x = point(agent_xy, "agent_xy")?;
        let c = points(targets, self.names.len(), "targets")?;
        Ok(self.inner.reset(x, &c, t)?)
    }

    /// The barrier at `agent_xy` with the current plan and region centres.
    fn barrier(&self, agent_xy: &Bound<'_, PyAny>) -> Result<f64> {
        if !self.inner.is_ready() {
            return Err(Failure::Shield(shield::Error::NotReset));
        }
        Ok(self.inner.barrier(point(agent_xy, "agent_xy")?))
    }

    /// Filters the learner's action `u_rl` at time `t`. `targets_xy` and `targets_vel`: region
    /// centres and velocities (m per step), shape `(k, 2)`. Returns the action to execute and
    /// an info dict: `u_cbf`, `barrier`, `slack`, `intervened`, `feasible`, `deadline`,
    /// `event` and `hits`.
    fn filter<'py>(
        &mut self,
        py: Python<'py>,
        agent_xy: &Bound<'py, PyAny>,
        u_rl: &Bound<'py, PyAny>,
        targets_xy: &Bound<'py, PyAny>,
        targets_vel: &Bound<'py, PyAny>,
        t: i64,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyDict>)> {
        let k = self.names.len();
        let x = point(agent_xy, "agent_xy")?;
        let u = point(u_rl, "u_rl")?;
        let c = points(targets_xy, k, "targets_xy")?;
        let v = points(targets_vel, k, "targets_vel")?;
        let states: Vec<TargetState> = c
            .into_iter()
            .zip(v)
            .map(|(position, velocity)| TargetState { position, velocity })
            .collect();
        let report = self.inner.filter(x, u, &states, t).map_err(Failure::Shield)?;
        let info = report_dict(py, &report, &self.names)?;
        Ok((vec2(py, report.action), info))
    }

    fn __repr__(&self) -> String {
        format!("Shield(mode='{}', regions={:?})", self.mode(), self.names)
    }
}
