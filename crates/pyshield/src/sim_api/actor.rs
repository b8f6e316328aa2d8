//! `Actor`: a trained actor of a policy file (`sim::actor`), its actions from numpy, and the
//! file written from the layers `pyshield.export_policy` takes out of a learner.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;

use numpy::{PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use sim::actor::{ACTION_DIM, ActorInfo, Reference, Workspace};

use crate::arrays::{f64_array, finite, values};
use crate::errors::{Failure, Result};

/// What an actor pickles to: its file's bytes and its name.
type Pickled<'py> = (Bound<'py, PyBytes>, String);

/// A float32 matrix for Python.
type Floats2<'py> = Bound<'py, PyArray2<f32>>;

/// A trained deterministic actor, read from a policy file (see `pyshield.export_policy`).
#[pyclass(frozen, module = "pyshield._pyshield")]
pub(crate) struct Actor {
    pub(crate) inner: Arc<sim::Actor>,
}

/// `obj` as float32 values with its shape, checked finite.
fn floats(obj: &Bound<'_, PyAny>, what: &str) -> Result<(Vec<f32>, Vec<usize>)> {
    let a = f64_array(obj, what)?;
    let shape = a.shape().to_vec();
    let v = values(&a, what)?;
    finite(&v, shape.get(1).copied().unwrap_or(1), what)?;
    Ok((v.into_iter().map(|x| x as f32).collect(), shape))
}

#[pymethods]
impl Actor {
    /// Reads a policy file (and checks its reference rows, if it has any).
    #[staticmethod]
    fn load(path: PathBuf) -> Result<Actor> {
        let a = sim::Actor::load(&path).map_err(Failure::PolicyFile)?;
        Ok(Actor { inner: Arc::new(a) })
    }

    /// An actor from its layers (`weights[i]` of shape `(out, in)`, `biases[i]` of shape
    /// `(out,)`, input layer first) and what describes it: `metadata` holds `scenario`,
    /// `activation`, `output`, `action_low`, `action_high` (JSON lists), `library`,
    /// `library_version` and `algorithm`; the format's own keys are added here.
    /// `reference_obs` (`(n, obs_dim)`) and `reference_actions` (`(n, 2)`) are the learner's
    /// actions on some observations, kept in the file and checked against this code.
    #[staticmethod]
    #[pyo3(signature = (weights, biases, metadata, reference_obs = None, reference_actions = None))]
    fn from_layers(
        weights: Vec<Bound<'_, PyAny>>,
        biases: Vec<Bound<'_, PyAny>>,
        metadata: HashMap<String, String>,
        reference_obs: Option<&Bound<'_, PyAny>>,
        reference_actions: Option<&Bound<'_, PyAny>>,
    ) -> Result<Actor> {
        if weights.is_empty() || weights.len() != biases.len() {
            return Err(Failure::Input(format!(
                "weights and biases: expected one of each per layer, got {} and {}",
                weights.len(),
                biases.len()
            )));
        }
        let mut layers = Vec::with_capacity(weights.len());
        let mut sizes = Vec::new();
        for (i, (w, b)) in weights.iter().zip(&biases).enumerate() {
            let (w, ws) = floats(w, &format!("weights[{i}]"))?;
            let (b, bs) = floats(b, &format!("biases[{i}]"))?;
            if ws.len() != 2 || bs != [ws[0]] {
                return Err(Failure::Input(format!(
                    "layer {i}: expected a weight of shape (out, in) and a bias of shape (out,), \
                     got {ws:?} and {bs:?}"
                )));
            }
            if i == 0 {
                sizes.push(ws[1]);
            } else if ws[1] != sizes[i] {
                return Err(Failure::Input(format!(
                    "layer {i}: takes {} inputs, the layer before gives {}",
                    ws[1], sizes[i]
                )));
            }
            sizes.push(ws[0]);
            layers.push((w, b));
        }
        let mut meta: HashMap<String, String> = ActorInfo {
            scenario: String::new(),
            sizes: sizes.clone(),
            activation: sim::actor::Activation::Relu,
            output: sim::actor::Output::Tanh,
            action_low: [-1.0; ACTION_DIM],
            action_high: [1.0; ACTION_DIM],
            library: String::new(),
            library_version: String::new(),
            algorithm: String::new(),
        }
        .metadata()
        .into_iter()
        .filter(|(k, _)| {
            !matches!(
                k.as_str(),
                "scenario"
                    | "activation"
                    | "output"
                    | "action_low"
                    | "action_high"
                    | "library"
                    | "library_version"
                    | "algorithm"
            )
        })
        .collect();
        meta.extend(metadata);
        meta.insert("sizes".into(), format!("{sizes:?}"));
        let info = ActorInfo::from_metadata(&meta)
            .map_err(|e| Failure::Input(format!("metadata: {e}")))?;
        let reference = match (reference_obs, reference_actions) {
            (None, None) => Reference::default(),
            (Some(o), Some(a)) => {
                let (obs, os) = floats(o, "reference_obs")?;
                let (actions, acts) = floats(a, "reference_actions")?;
                if os.len() != 2 || os[1] != sizes[0] || acts != [os[0], ACTION_DIM] {
                    return Err(Failure::Input(format!(
                        "reference_obs and reference_actions: expected shapes (n, {}) and \
                         (n, {ACTION_DIM}), got {os:?} and {acts:?}",
                        sizes[0]
                    )));
                }
                Reference { obs, actions }
            }
            _ => {
                return Err(Failure::Input(
                    "reference_obs and reference_actions: give both or neither".into(),
                ));
            }
        };
        let actor =
            sim::Actor::new(info, layers, reference).map_err(|e| Failure::Input(e.to_string()))?;
        Ok(Actor { inner: Arc::new(actor) })
    }

    /// An actor from the bytes of a policy file (what `to_bytes` gives), named `name` in
    /// rollout summaries (default `actor`).
    #[staticmethod]
    #[pyo3(signature = (data, name = None))]
    fn from_bytes(data: &[u8], name: Option<String>) -> Result<Actor> {
        let a = sim::Actor::from_bytes(data).map_err(|error| {
            Failure::PolicyFile(sim::PolicyFileError { path: PathBuf::from("<bytes>"), error })
        })?;
        Ok(Actor { inner: Arc::new(a.with_name(name.unwrap_or_else(|| "actor".into()))) })
    }

    /// The bytes of its policy file.
    fn to_bytes<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyBytes>> {
        let bytes = self.inner.to_bytes().map_err(|e| Failure::State(e.to_string()))?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// Pickling (multiprocessing, Ray's object store): the file's bytes.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Pickled<'py>)> {
        let from_bytes = py.get_type::<Actor>().getattr("from_bytes")?;
        Ok((from_bytes, (self.to_bytes(py)?, self.inner.name().to_owned())))
    }

    /// Its name in rollout summaries: the file's name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name().to_owned()
    }

    /// Writes the policy file.
    fn save(&self, path: PathBuf) -> Result<()> {
        self.inner.save(&path).map_err(Failure::PolicyFile)
    }

    /// The deterministic actions (float32, in the action bounds) of one observation
    /// (`(obs_dim,)` gives `(2,)`) or of a batch (`(n, obs_dim)` gives `(n, 2)`).
    fn act<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArrayDyn<f32>>> {
        let d = self.inner.info().obs_dim();
        let (x, shape) = floats(obs, "obs")?;
        let rows = match shape[..] {
            [n] if n == d => None,
            [n, m] if m == d => Some(n),
            _ => {
                return Err(Failure::Input(format!(
                    "obs: expected an array of shape ({d},) or (N, {d}), got shape {shape:?}"
                )));
            }
        };
        let n = rows.unwrap_or(1);
        let mut out = vec![0.0f32; n * ACTION_DIM];
        py.detach(|| self.inner.act(&x, &mut out, &mut Workspace::default()));
        let dims: Vec<usize> = match rows {
            None => vec![ACTION_DIM],
            Some(n) => vec![n, ACTION_DIM],
        };
        PyArray1::from_vec(py, out)
            .reshape(dims)
            .map_err(|e| Failure::State(format!("actions: {e}")))
    }

    /// The largest difference between this code's actions and the learner's recorded ones on
    /// the first `rows` reference rows (all of them by default), with its row; `None` if the
    /// file has none.
    #[pyo3(signature = (rows = None))]
    fn reference_error(&self, py: Python<'_>, rows: Option<usize>) -> Option<(f32, usize)> {
        py.detach(|| self.inner.reference_error(rows.unwrap_or(usize::MAX)))
    }

    /// The recorded reference observations `(n, obs_dim)` and actions `(n, 2)`.
    fn reference<'py>(&self, py: Python<'py>) -> Result<(Floats2<'py>, Floats2<'py>)> {
        let r = self.inner.reference();
        let reshape = |v: &[f32], cols: usize| {
            PyArray1::from_slice(py, v)
                .reshape([v.len() / cols.max(1), cols])
                .map_err(|e| Failure::State(format!("reference: {e}")))
        };
        Ok((reshape(&r.obs, self.inner.info().obs_dim())?, reshape(&r.actions, ACTION_DIM)?))
    }

    /// The file's metadata.
    #[getter]
    fn metadata(&self) -> HashMap<String, String> {
        self.inner.info().metadata()
    }

    /// Values per observation.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.inner.info().obs_dim()
    }

    /// Layer widths, input first.
    #[getter]
    fn sizes(&self) -> Vec<usize> {
        self.inner.info().sizes.clone()
    }

    /// The scenario it was trained on.
    #[getter]
    fn scenario(&self) -> String {
        self.inner.info().scenario.clone()
    }

    fn __repr__(&self) -> String {
        let i = self.inner.info();
        format!(
            "Actor({} {} {:?} {} on '{}')",
            i.library,
            i.algorithm,
            i.sizes,
            i.activation.name(),
            i.scenario
        )
    }
}
