//! Trained actors: a multilayer perceptron read from a `safetensors` file and run on many
//! observations at once.
//!
//! The file (written by `pyshield.export_policy`, or by [`Actor::to_bytes`]) holds the layers
//! as `layer.{i}.weight` (`[out, in]`, float32) and `layer.{i}.bias` (`[out]`), and string
//! metadata that says what the network expects and how its output becomes an action; it may
//! also hold observations with the learner's own actions on them (`reference.obs`,
//! `reference.actions`), which [`Actor::from_bytes`] replays to check that this code computes
//! what the learner computed. The format, key by key: `docs/policies.md`.
//!
//! The observation is the one [`batch::observe`](crate::batch::observe) writes; the action is
//! the learner's, in `[low, high]` per axis, and the environment moves by `action * u_max`
//! (then scaled onto the input disc), as the Python environments do.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use nalgebra::DMatrix;
use safetensors::{Dtype, SafeTensors, tensor::TensorView};

use crate::scenario::Scenario;

/// The value of the `format` metadata key.
pub const FORMAT: &str = "pyshield.mlp-policy";
/// The value of the `format_version` metadata key this code reads and writes.
pub const FORMAT_VERSION: &str = "1";
/// The value of the `obs_layout` metadata key: the observation of
/// [`batch::observe`](crate::batch::observe).
pub const OBS_LAYOUT: &str = "agent[x,y] target[k][x,y,vx,vy] time_left/horizon";
/// The value of the `action_units` metadata key: the environment moves by `action * u_max`.
pub const ACTION_UNITS: &str = "u_max";
/// The environment's action: a velocity command in the plane.
pub const ACTION_DIM: usize = 2;
/// How far this code's action may lie from a reference action of the file when it loads it.
pub const REFERENCE_TOLERANCE: f32 = 1e-4;
/// Reference rows replayed on load (all of them are checked by [`Actor::reference_error`]).
const REFERENCE_ROWS_ON_LOAD: usize = 64;
/// The fewest rows a batched product has: fewer are padded with zeros, so that every row goes
/// through the same matrix-product kernel and its action has the same bits in any batch.
const MIN_ROWS: usize = 8;

/// The nonlinearity after each hidden layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Activation {
    /// `max(x, 0)`.
    Relu,
    /// `tanh(x)`.
    Tanh,
}

/// How the last layer's values become the action.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Output {
    /// `low + (tanh(y) + 1) / 2 * (high - low)`: SAC's squashed Gaussian mode, TD3's actor.
    Tanh,
    /// `clamp(y, low, high)`: a Gaussian policy's mean (PPO).
    Clip,
}

impl Activation {
    /// Its name in the file's metadata.
    pub fn name(self) -> &'static str {
        match self {
            Activation::Relu => "relu",
            Activation::Tanh => "tanh",
        }
    }
}

impl Output {
    /// Its name in the file's metadata.
    pub fn name(self) -> &'static str {
        match self {
            Output::Tanh => "tanh",
            Output::Clip => "clip",
        }
    }
}

/// What the file says about the network and where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct ActorInfo {
    /// The scenario it was trained on (its `name`).
    pub scenario: String,
    /// Layer widths, input first: `[obs_dim, hidden..., 2]`.
    pub sizes: Vec<usize>,
    /// After each hidden layer.
    pub activation: Activation,
    /// After the last layer.
    pub output: Output,
    /// The action's lower bounds, per axis.
    pub action_low: [f32; ACTION_DIM],
    /// The action's upper bounds, per axis.
    pub action_high: [f32; ACTION_DIM],
    /// Library that trained it (`sbx`, `stable-baselines3`, ...).
    pub library: String,
    /// Its version.
    pub library_version: String,
    /// The algorithm (`SAC`, `TD3`, `PPO`, ...).
    pub algorithm: String,
}

impl ActorInfo {
    /// Values per observation.
    pub fn obs_dim(&self) -> usize {
        self.sizes[0]
    }

    /// Reads and checks the metadata of a policy file.
    pub fn from_metadata(meta: &HashMap<String, String>) -> Result<ActorInfo, ActorError> {
        exact(meta, "format", FORMAT)?;
        exact(meta, "format_version", FORMAT_VERSION)?;
        exact(meta, "obs_layout", OBS_LAYOUT)?;
        exact(meta, "action_units", ACTION_UNITS)?;
        exact(meta, "action_dim", &ACTION_DIM.to_string())?;
        let sizes: Vec<usize> = numbers(meta, "sizes")?;
        let sizes_text = get(meta, "sizes")?;
        if sizes.len() < 2 || sizes.contains(&0) {
            return Err(bad("sizes", sizes_text, "expected [inputs, hidden..., outputs], none 0"));
        }
        if sizes[sizes.len() - 1] != ACTION_DIM {
            return Err(bad("sizes", sizes_text, "the last layer must give the 2 action values"));
        }
        let obs_dim = get(meta, "obs_dim")?;
        if obs_dim.parse::<usize>().ok() != Some(sizes[0]) {
            return Err(bad("obs_dim", obs_dim, format!("the first layer takes {}", sizes[0])));
        }
        let activation = match get(meta, "activation")? {
            "relu" => Activation::Relu,
            "tanh" => Activation::Tanh,
            v => return Err(bad("activation", v, "expected relu or tanh")),
        };
        let output = match get(meta, "output")? {
            "tanh" => Output::Tanh,
            "clip" => Output::Clip,
            v => return Err(bad("output", v, "expected tanh or clip")),
        };
        let action_low = bounds(meta, "action_low")?;
        let action_high = bounds(meta, "action_high")?;
        if (0..ACTION_DIM).any(|i| action_low[i] >= action_high[i]) {
            return Err(bad("action_high", get(meta, "action_high")?, "must exceed action_low"));
        }
        Ok(ActorInfo {
            scenario: get(meta, "scenario")?.to_owned(),
            sizes,
            activation,
            output,
            action_low,
            action_high,
            library: get(meta, "library")?.to_owned(),
            library_version: get(meta, "library_version")?.to_owned(),
            algorithm: get(meta, "algorithm")?.to_owned(),
        })
    }

    /// The metadata of its file: the keys [`from_metadata`](Self::from_metadata) reads.
    pub fn metadata(&self) -> HashMap<String, String> {
        let list = |v: &[f32]| {
            let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
            format!("[{}]", items.join(", "))
        };
        let sizes: Vec<String> = self.sizes.iter().map(usize::to_string).collect();
        [
            ("format", FORMAT.to_owned()),
            ("format_version", FORMAT_VERSION.to_owned()),
            ("scenario", self.scenario.clone()),
            ("obs_dim", self.obs_dim().to_string()),
            ("obs_layout", OBS_LAYOUT.to_owned()),
            ("action_dim", ACTION_DIM.to_string()),
            ("action_low", list(&self.action_low)),
            ("action_high", list(&self.action_high)),
            ("action_units", ACTION_UNITS.to_owned()),
            ("sizes", format!("[{}]", sizes.join(", "))),
            ("activation", self.activation.name().to_owned()),
            ("output", self.output.name().to_owned()),
            ("library", self.library.clone()),
            ("library_version", self.library_version.clone()),
            ("algorithm", self.algorithm.clone()),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_owned(), v))
        .collect()
    }
}

/// Why a policy file cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ActorError {
    /// Not a readable `safetensors` file (truncated, a bad header, ...).
    #[error("not a safetensors file: {0}")]
    Format(String),
    /// A metadata key is missing.
    #[error("metadata key '{0}' is missing (export the policy with pyshield.export_policy)")]
    MissingMetadata(&'static str),
    /// A metadata value that cannot be used.
    #[error("metadata '{key}' = {value:?}: {reason}")]
    BadMetadata {
        /// The key.
        key: &'static str,
        /// Its value in the file.
        value: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A tensor the metadata implies is missing.
    #[error("tensor '{0}' is missing")]
    MissingTensor(String),
    /// A tensor the format does not have.
    #[error("tensor '{0}' is not part of a policy file (layers are layer.{{i}}.weight/bias)")]
    UnexpectedTensor(String),
    /// A tensor of another element type.
    #[error("tensor '{name}' is {dtype}, expected F32")]
    Dtype {
        /// The tensor.
        name: String,
        /// Its element type.
        dtype: String,
    },
    /// A tensor of the wrong shape.
    #[error("tensor '{name}' has shape {got:?}, expected {expected:?}")]
    Shape {
        /// The tensor.
        name: String,
        /// What the layer sizes imply.
        expected: Vec<usize>,
        /// What the file holds.
        got: Vec<usize>,
    },
    /// A NaN or infinite value.
    #[error("tensor '{name}' holds a non-finite value ({value}) at flat index {index}")]
    NonFinite {
        /// The tensor.
        name: String,
        /// Where, in row-major order.
        index: usize,
        /// The value.
        value: f32,
    },
    /// This code's action differs from the learner's action recorded in the file.
    #[error(
        "the recorded action of reference row {row} is {want:?}, this network gives {got:?} \
         (difference {diff:e} > {REFERENCE_TOLERANCE:e}): the file's metadata does not describe \
         the network"
    )]
    Reference {
        /// The reference row.
        row: usize,
        /// The recorded action.
        want: [f32; ACTION_DIM],
        /// This code's action.
        got: [f32; ACTION_DIM],
        /// The largest difference of one axis.
        diff: f32,
    },
    /// The policy does not fit the scenario.
    #[error("{what}: the policy has {policy}, the scenario {scenario}")]
    Mismatch {
        /// What differs.
        what: &'static str,
        /// The policy's value.
        policy: String,
        /// The scenario's value.
        scenario: String,
    },
    /// The file could not be read or written.
    #[error("{0}")]
    Io(String),
}

/// A policy file that could not be used: which file, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("policy file {}: {error}", path.display())]
pub struct PolicyFileError {
    /// The file.
    pub path: PathBuf,
    /// Why.
    pub error: ActorError,
}

#[derive(Debug, Clone, PartialEq)]
struct Layer {
    /// `in x out`, so that a batch `rows x in` times it is `rows x out`.
    weight: DMatrix<f32>,
    bias: Vec<f32>,
}

/// Observations with the learner's actions on them, kept in the file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Reference {
    /// `rows x obs_dim`, row-major.
    pub obs: Vec<f32>,
    /// `rows x 2`, row-major.
    pub actions: Vec<f32>,
}

impl Reference {
    /// Rows.
    pub fn rows(&self) -> usize {
        self.actions.len() / ACTION_DIM
    }
}

/// A trained deterministic actor.
#[derive(Debug, Clone, PartialEq)]
pub struct Actor {
    info: ActorInfo,
    layers: Vec<Layer>,
    reference: Reference,
    name: String,
}

/// The work buffers of [`Actor::act`]: one per worker, reused from call to call.
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    input: DMatrix<f32>,
    hidden: Vec<DMatrix<f32>>,
}

fn get<'a>(meta: &'a HashMap<String, String>, key: &'static str) -> Result<&'a str, ActorError> {
    meta.get(key).map(String::as_str).ok_or(ActorError::MissingMetadata(key))
}

fn bad(key: &'static str, value: &str, reason: impl Into<String>) -> ActorError {
    ActorError::BadMetadata { key, value: value.to_owned(), reason: reason.into() }
}

fn exact(meta: &HashMap<String, String>, key: &'static str, want: &str) -> Result<(), ActorError> {
    let v = get(meta, key)?;
    if v == want { Ok(()) } else { Err(bad(key, v, format!("this version reads {want:?}"))) }
}

/// A JSON list of numbers.
fn numbers<T: serde::de::DeserializeOwned>(
    meta: &HashMap<String, String>,
    key: &'static str,
) -> Result<Vec<T>, ActorError> {
    let v = get(meta, key)?;
    serde_json::from_str(v)
        .map_err(|e| bad(key, v, format!("expected a JSON list of numbers ({e})")))
}

fn bounds(meta: &HashMap<String, String>, key: &'static str) -> Result<[f32; 2], ActorError> {
    let v: Vec<f32> = numbers(meta, key)?;
    match v[..] {
        [a, b] if a.is_finite() && b.is_finite() => Ok([a, b]),
        _ => Err(bad(key, get(meta, key)?, "expected two finite numbers (one per action axis)")),
    }
}

/// The values of a float32 tensor of shape `shape`.
fn floats(tensors: &SafeTensors<'_>, name: &str, shape: &[usize]) -> Result<Vec<f32>, ActorError> {
    let view = tensors.tensor(name).map_err(|_| ActorError::MissingTensor(name.to_owned()))?;
    if view.dtype() != Dtype::F32 {
        return Err(ActorError::Dtype {
            name: name.to_owned(),
            dtype: format!("{:?}", view.dtype()),
        });
    }
    if view.shape() != shape {
        return Err(ActorError::Shape {
            name: name.to_owned(),
            expected: shape.to_vec(),
            got: view.shape().to_vec(),
        });
    }
    let values: Vec<f32> =
        view.data().chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
    match values.iter().position(|x| !x.is_finite()) {
        Some(index) => {
            Err(ActorError::NonFinite { name: name.to_owned(), index, value: values[index] })
        }
        None => Ok(values),
    }
}

impl Actor {
    /// Reads a policy file; `name` in the rollout summary is the file's name.
    pub fn load(path: &Path) -> Result<Actor, PolicyFileError> {
        let fail = |error| PolicyFileError { path: path.to_owned(), error };
        let bytes = std::fs::read(path).map_err(|e| fail(ActorError::Io(e.to_string())))?;
        let mut actor = Actor::from_bytes(&bytes).map_err(fail)?;
        actor.name = path
            .file_name()
            .map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned());
        Ok(actor)
    }

    /// Reads a policy file's bytes and replays its first reference rows.
    pub fn from_bytes(bytes: &[u8]) -> Result<Actor, ActorError> {
        let (_, header) =
            SafeTensors::read_metadata(bytes).map_err(|e| ActorError::Format(e.to_string()))?;
        let tensors =
            SafeTensors::deserialize(bytes).map_err(|e| ActorError::Format(e.to_string()))?;
        let empty = HashMap::new();
        let info = ActorInfo::from_metadata(header.metadata().as_ref().unwrap_or(&empty))?;
        let mut expected = vec!["reference.obs".to_owned(), "reference.actions".to_owned()];
        let mut weights = Vec::new();
        for (i, w) in info.sizes.windows(2).enumerate() {
            let (wn, bn) = (format!("layer.{i}.weight"), format!("layer.{i}.bias"));
            weights.push((floats(&tensors, &wn, &[w[1], w[0]])?, floats(&tensors, &bn, &[w[1]])?));
            expected.extend([wn, bn]);
        }
        if let Some(extra) = tensors.names().into_iter().find(|n| !expected.iter().any(|e| e == n))
        {
            return Err(ActorError::UnexpectedTensor(extra.to_owned()));
        }
        let has = |n: &str| tensors.names().contains(&n);
        let reference = match (has("reference.obs"), has("reference.actions")) {
            (false, false) => Reference::default(),
            (true, false) => return Err(ActorError::MissingTensor("reference.actions".into())),
            (false, true) => return Err(ActorError::MissingTensor("reference.obs".into())),
            (true, true) => {
                let view = tensors
                    .tensor("reference.actions")
                    .map_err(|e| ActorError::Format(e.to_string()))?;
                let rows = view.shape().first().copied().unwrap_or(0);
                Reference {
                    actions: floats(&tensors, "reference.actions", &[rows, ACTION_DIM])?,
                    obs: floats(&tensors, "reference.obs", &[rows, info.obs_dim()])?,
                }
            }
        };
        let actor = Actor::new(info, weights, reference)?;
        actor.check_reference(REFERENCE_ROWS_ON_LOAD)?;
        Ok(actor)
    }

    /// An actor from its description and layers (`(weight [out, in] row-major, bias)`, input
    /// layer first), with reference rows to keep in its file (may be empty).
    pub fn new(
        info: ActorInfo,
        weights: Vec<(Vec<f32>, Vec<f32>)>,
        reference: Reference,
    ) -> Result<Actor, ActorError> {
        if weights.len() + 1 != info.sizes.len() {
            return Err(bad(
                "sizes",
                &format!("{:?}", info.sizes),
                format!("{} layers given", weights.len()),
            ));
        }
        let mut layers = Vec::with_capacity(weights.len());
        for (i, ((w, b), io)) in weights.into_iter().zip(info.sizes.windows(2)).enumerate() {
            let (n_in, n_out) = (io[0], io[1]);
            for (name, got, want) in [("weight", w.len(), n_in * n_out), ("bias", b.len(), n_out)] {
                if got != want {
                    return Err(ActorError::Shape {
                        name: format!("layer.{i}.{name}"),
                        expected: if name == "weight" { vec![n_out, n_in] } else { vec![n_out] },
                        got: vec![got],
                    });
                }
            }
            for (name, v) in [("weight", &w), ("bias", &b)] {
                if let Some(index) = v.iter().position(|x| !x.is_finite()) {
                    return Err(ActorError::NonFinite {
                        name: format!("layer.{i}.{name}"),
                        index,
                        value: v[index],
                    });
                }
            }
            // `[out, in]` row-major is `in x out` column-major: the transpose, as it is.
            layers.push(Layer { weight: DMatrix::from_vec(n_in, n_out, w), bias: b });
        }
        let rows = reference.rows();
        if reference.actions.len() != rows * ACTION_DIM
            || reference.obs.len() != rows * info.obs_dim()
        {
            return Err(ActorError::Shape {
                name: "reference.obs".into(),
                expected: vec![rows, info.obs_dim()],
                got: vec![reference.obs.len()],
            });
        }
        Ok(Actor { info, layers, reference, name: "actor".into() })
    }

    /// What the file says.
    pub fn info(&self) -> &ActorInfo {
        &self.info
    }

    /// The reference rows kept with it.
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// Its name in a rollout summary: the file's name, or `actor`.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The same actor under another name.
    pub fn with_name(mut self, name: impl Into<String>) -> Actor {
        self.name = name.into();
        self
    }

    /// The file's bytes (what [`from_bytes`](Self::from_bytes) reads back to an equal actor).
    pub fn to_bytes(&self) -> Result<Vec<u8>, ActorError> {
        let to_bytes = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let mut data: BTreeMap<String, (Vec<usize>, Vec<u8>)> = BTreeMap::new();
        for (i, l) in self.layers.iter().enumerate() {
            let (n_in, n_out) = l.weight.shape();
            data.insert(
                format!("layer.{i}.weight"),
                (vec![n_out, n_in], to_bytes(l.weight.as_slice())),
            );
            data.insert(format!("layer.{i}.bias"), (vec![n_out], to_bytes(&l.bias)));
        }
        let rows = self.reference.rows();
        if rows > 0 {
            data.insert(
                "reference.obs".into(),
                (vec![rows, self.info.obs_dim()], to_bytes(&self.reference.obs)),
            );
            data.insert(
                "reference.actions".into(),
                (vec![rows, ACTION_DIM], to_bytes(&self.reference.actions)),
            );
        }
        let views = data
            .iter()
            .map(|(k, (shape, bytes))| {
                TensorView::new(Dtype::F32, shape.clone(), bytes).map(|v| (k.as_str(), v))
            })
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| ActorError::Format(e.to_string()))?;
        safetensors::serialize(views, Some(self.info.metadata()))
            .map_err(|e| ActorError::Format(e.to_string()))
    }

    /// Writes the file.
    pub fn save(&self, path: &Path) -> Result<(), PolicyFileError> {
        let fail = |error| PolicyFileError { path: path.to_owned(), error };
        let bytes = self.to_bytes().map_err(fail)?;
        std::fs::write(path, bytes).map_err(|e| fail(ActorError::Io(e.to_string())))
    }

    /// `Ok` if the scenario gives the observation the actor takes, and (with `same_name`) has
    /// the name the actor was trained on.
    pub fn check_scenario(&self, scenario: &Scenario, same_name: bool) -> Result<(), ActorError> {
        if scenario.obs_dim() != self.info.obs_dim() {
            return Err(ActorError::Mismatch {
                what: "observation size",
                policy: format!("{} inputs", self.info.obs_dim()),
                scenario: format!(
                    "'{}' gives {} values ({} targets)",
                    scenario.name,
                    scenario.obs_dim(),
                    scenario.targets.len()
                ),
            });
        }
        if same_name && scenario.name != self.info.scenario {
            return Err(ActorError::Mismatch {
                what: "scenario",
                policy: format!("been trained on '{}'", self.info.scenario),
                scenario: format!("is '{}' (allow it with --any-scenario)", scenario.name),
            });
        }
        Ok(())
    }

    /// The largest difference between this code's actions and the first `rows` reference
    /// actions, with the row where it occurs (`None` without reference rows).
    pub fn reference_error(&self, rows: usize) -> Option<(f32, usize)> {
        let rows = rows.min(self.reference.rows());
        if rows == 0 {
            return None;
        }
        let mut got = vec![0.0; rows * ACTION_DIM];
        self.act(
            &self.reference.obs[..rows * self.info.obs_dim()],
            &mut got,
            &mut Workspace::default(),
        );
        let mut worst = (0.0f32, 0);
        for (r, (g, w)) in got
            .chunks_exact(ACTION_DIM)
            .zip(self.reference.actions.chunks_exact(ACTION_DIM))
            .enumerate()
        {
            let d = g.iter().zip(w).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
            if d > worst.0 || d.is_nan() {
                worst = (d, r);
            }
        }
        Some(worst)
    }

    fn check_reference(&self, rows: usize) -> Result<(), ActorError> {
        match self.reference_error(rows) {
            Some((diff, row)) if diff.is_nan() || diff > REFERENCE_TOLERANCE => {
                let mut got = [0.0; ACTION_DIM];
                let d = self.info.obs_dim();
                self.act(
                    &self.reference.obs[row * d..(row + 1) * d],
                    &mut got,
                    &mut Workspace::default(),
                );
                let w = &self.reference.actions[row * ACTION_DIM..(row + 1) * ACTION_DIM];
                Err(ActorError::Reference { row, want: [w[0], w[1]], got, diff })
            }
            _ => Ok(()),
        }
    }

    /// The deterministic actions of `obs.len() / obs_dim` observations (row-major) into
    /// `out` (two values per observation), in `[low, high]`. A row's action does not depend
    /// on the other rows: it has the same bits in a batch of any size.
    ///
    /// # Panics
    /// If `obs` is not a whole number of observations or `out` has not two values for each.
    pub fn act(&self, obs: &[f32], out: &mut [f32], ws: &mut Workspace) {
        let d = self.info.obs_dim();
        assert!(obs.len() % d == 0 && out.len() * d == obs.len() * ACTION_DIM, "batch shape");
        let rows = obs.len() / d;
        let padded = rows.max(MIN_ROWS);
        if ws.input.shape() != (padded, d) {
            ws.input = DMatrix::zeros(padded, d);
        }
        for (r, o) in obs.chunks_exact(d).enumerate() {
            for (c, &x) in o.iter().enumerate() {
                ws.input[(r, c)] = x;
            }
        }
        ws.hidden.resize_with(self.layers.len(), || DMatrix::zeros(0, 0));
        let last = self.layers.len() - 1;
        for (i, layer) in self.layers.iter().enumerate() {
            let (prev, rest) = ws.hidden.split_at_mut(i);
            let x = if i == 0 { &ws.input } else { &prev[i - 1] };
            let y = &mut rest[0];
            if y.shape() != (padded, layer.bias.len()) {
                *y = DMatrix::zeros(padded, layer.bias.len());
            }
            y.gemm(1.0, x, &layer.weight, 0.0);
            for (mut col, &b) in y.column_iter_mut().zip(&layer.bias) {
                for v in col.iter_mut() {
                    let z = *v + b;
                    *v = match (i == last, self.info.activation) {
                        (true, _) => z,
                        (false, Activation::Relu) => z.max(0.0),
                        (false, Activation::Tanh) => z.tanh(),
                    };
                }
            }
        }
        let y = &ws.hidden[last];
        let (lo, hi) = (self.info.action_low, self.info.action_high);
        for (r, a) in out.chunks_exact_mut(ACTION_DIM).enumerate() {
            for (j, v) in a.iter_mut().enumerate() {
                let z = y[(r, j)];
                *v = match self.info.output {
                    // As Stable-Baselines3's `unscale_action`, in float32.
                    Output::Tanh => lo[j] + 0.5 * (z.tanh() + 1.0) * (hi[j] - lo[j]),
                    Output::Clip => z.clamp(lo[j], hi[j]),
                };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn tiny(output: Output) -> Actor {
        let info = ActorInfo {
            scenario: "case1".into(),
            sizes: vec![11, 16, 16, 2],
            activation: Activation::Relu,
            output,
            action_low: [-1.0, -1.0],
            action_high: [1.0, 1.0],
            library: "test".into(),
            library_version: "0".into(),
            algorithm: "SAC".into(),
        };
        let mut seed = 1u32;
        let mut next = move || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1u32 << 24) as f32 - 0.5
        };
        let weights = info
            .sizes
            .windows(2)
            .map(|w| {
                ((0..w[0] * w[1]).map(|_| next()).collect(), (0..w[1]).map(|_| next()).collect())
            })
            .collect();
        Actor::new(info, weights, Reference::default()).unwrap()
    }

    #[test]
    fn a_row_has_the_same_bits_in_any_batch() {
        let a = tiny(Output::Tanh);
        let obs: Vec<f32> = (0..11 * 40).map(|i| ((i * 37) % 101) as f32 / 50.0 - 1.0).collect();
        let mut all = vec![0.0; 80];
        a.act(&obs, &mut all, &mut Workspace::default());
        let mut ws = Workspace::default();
        for r in 0..40 {
            let mut one = [0.0; 2];
            a.act(&obs[r * 11..(r + 1) * 11], &mut one, &mut ws);
            assert_eq!(one.map(f32::to_bits), [all[2 * r].to_bits(), all[2 * r + 1].to_bits()]);
        }
        assert!(all.iter().all(|v| v.abs() <= 1.0) && all.iter().any(|v| v.abs() > 0.01));
    }

    #[test]
    fn the_file_reads_back_equal() {
        let a = tiny(Output::Clip);
        let b = Actor::from_bytes(&a.to_bytes().unwrap()).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn a_wrong_reference_is_refused() {
        let mut a = tiny(Output::Tanh);
        a.reference = Reference { obs: vec![0.5; 11], actions: vec![0.0, 0.0] };
        let mut right = [0.0; 2];
        a.act(&a.reference.obs.clone(), &mut right, &mut Workspace::default());
        a.reference.actions = right.to_vec();
        assert!(Actor::from_bytes(&a.to_bytes().unwrap()).is_ok());
        a.reference.actions[1] += 0.01;
        let e = Actor::from_bytes(&a.to_bytes().unwrap()).unwrap_err();
        assert!(matches!(e, ActorError::Reference { row: 0, .. }), "{e}");
    }
}
