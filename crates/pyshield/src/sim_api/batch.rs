//! `BatchCore`: many environments stepped together in Rust with the GIL released, writing
//! into numpy buffers it owns.

use std::sync::Arc;

use numpy::ndarray::Dimension;
use numpy::{
    Element, PyArray, PyArray1, PyArray2, PyArrayMethods, PyReadwriteArray, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use sim::batch::{Batch, InfoBuffers, StepBuffers};

use sim::metrics::Stat;

use super::{Scenario, stats_dict};
use crate::arrays::{expect_shape, f64_array, finite};
use crate::errors::{Failure, Result};
use crate::shield_api::parse_mode;

/// Buffers of a batch, owned here and handed to Python as numpy arrays written in place.
struct Buffers {
    obs: Py<PyArray2<f64>>,
    rewards: Py<PyArray1<f64>>,
    terminated: Py<PyArray1<bool>>,
    truncated: Py<PyArray1<bool>>,
    executed: Py<PyArray2<f64>>,
    u_cbf: Py<PyArray2<f64>>,
    barrier: Py<PyArray1<f64>>,
    slack: Py<PyArray1<f64>>,
    intervened: Py<PyArray1<bool>>,
    /// The executed action in the learner's units, `clip(u / action_scale, -1, 1)`, float32.
    executed_action: Py<PyArray2<f32>>,
}

/// `num_envs` environments stepped together in Rust on a pool of `threads` threads, with the
/// GIL released. Auto-reset is Gymnasium's `NEXT_STEP`; `reset_finished` gives same-step
/// reset instead. The arrays it returns are its own buffers, rewritten by every call.
/// The episodes that ended at a step: a mask over the environments, and their statistics by
/// key, one value per environment (zero where none ended).
type Ended<'py> = (Bound<'py, PyArray1<bool>>, Bound<'py, PyDict>);

#[pyclass(module = "pyshield._pyshield")]
pub(crate) struct BatchCore {
    inner: Batch,
    buffers: Buffers,
    /// The buffers returned the step before last (`fresh` steps): reused once Python holds
    /// none of their arrays any more.
    spare: Option<Buffers>,
    actions: Vec<f64>,
    scale: f64,
    targets: usize,
}

/// Locks one of the batch's own buffers for writing: an error, not a panic, while Python holds
/// a view of it that numpy's borrow checker sees.
fn write_lock<'py, T: Element, D: Dimension>(
    py: Python<'py>,
    buffer: &Py<PyArray<T, D>>,
    what: &str,
) -> Result<PyReadwriteArray<'py, T, D>> {
    buffer.bind(py).clone().try_readwrite().map_err(|e| Failure::State(format!("{what}: {e}")))
}

/// The locked buffer as a flat slice (the batch's buffers are contiguous).
fn flat<'a, T: Element, D: Dimension>(
    lock: &'a mut PyReadwriteArray<'_, T, D>,
    what: &str,
) -> Result<&'a mut [T]> {
    lock.as_slice_mut().map_err(|e| Failure::State(format!("{what}: {e}")))
}

fn zeros2<'py>(py: Python<'py>, n: usize, m: usize) -> Py<PyArray2<f64>> {
    PyArray2::zeros(py, [n, m], false).unbind()
}

fn zeros1<'py>(py: Python<'py>, n: usize) -> Py<PyArray1<f64>> {
    PyArray1::zeros(py, [n], false).unbind()
}

fn falses<'py>(py: Python<'py>, n: usize) -> Py<PyArray1<bool>> {
    PyArray1::from_vec(py, vec![false; n]).unbind()
}

impl Buffers {
    /// Whether this object holds the only reference to every array: Python has dropped them
    /// all (a view or an exported buffer holds a reference to its array), so writing them
    /// again changes nothing anyone can see.
    fn unshared(&self, _py: Python<'_>) -> bool {
        fn one<T>(array: &Py<T>) -> bool {
            // SAFETY: the pointer is a live object (this `Py` holds a reference to it) and
            // the caller holds the GIL (the `Python` token), as reading the count requires.
            unsafe { pyo3::ffi::Py_REFCNT(array.as_ptr()) == 1 }
        }
        one(&self.obs)
            && one(&self.rewards)
            && one(&self.terminated)
            && one(&self.truncated)
            && one(&self.executed)
            && one(&self.u_cbf)
            && one(&self.barrier)
            && one(&self.slack)
            && one(&self.intervened)
            && one(&self.executed_action)
    }

    /// Buffers of `n` environments with `dim` values per observation, all zero.
    fn zeros(py: Python<'_>, n: usize, dim: usize) -> Buffers {
        Buffers {
            obs: zeros2(py, n, dim),
            rewards: zeros1(py, n),
            terminated: falses(py, n),
            truncated: falses(py, n),
            executed: zeros2(py, n, 2),
            u_cbf: zeros2(py, n, 2),
            barrier: zeros1(py, n),
            slack: zeros1(py, n),
            intervened: falses(py, n),
            executed_action: PyArray2::zeros(py, [n, 2], false).unbind(),
        }
    }
}

#[pymethods]
impl BatchCore {
    #[new]
    #[pyo3(signature = (scenario, num_envs, *, shield = "exact", seed = 0, threads = None, action_scale = 1.0))]
    fn new(
        py: Python<'_>,
        scenario: &Scenario,
        num_envs: usize,
        shield: &str,
        seed: u64,
        threads: Option<usize>,
        action_scale: f64,
    ) -> Result<BatchCore> {
        if !(action_scale.is_finite() && action_scale > 0.0) {
            return Err(Failure::Parameter(format!(
                "action_scale: {action_scale} must be a positive number"
            )));
        }
        let threads = sim::rollout::threads_or_all(threads);
        let inner =
            Batch::new(Arc::clone(&scenario.inner), num_envs, parse_mode(shield)?, seed, threads)?;
        let dim = inner.obs_dim();
        let n = num_envs;
        let buffers = Buffers::zeros(py, n, dim);
        Ok(BatchCore {
            inner,
            buffers,
            spare: None,
            actions: vec![0.0; 2 * n],
            scale: action_scale,
            targets: scenario.inner.targets.len(),
        })
    }

    /// Number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.len()
    }

    /// Values per observation.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.inner.obs_dim()
    }

    /// Observations, shape `(num_envs, obs_dim)`.
    #[getter]
    fn obs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.buffers.obs.bind(py).clone()
    }

    /// Rewards of the last step.
    #[getter]
    fn rewards<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.buffers.rewards.bind(py).clone()
    }

    /// Always false: episodes end by time only.
    #[getter]
    fn terminated<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.buffers.terminated.bind(py).clone()
    }

    /// True where the last step ended an episode.
    #[getter]
    fn truncated<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.buffers.truncated.bind(py).clone()
    }

    /// The executed actions `u_rl + u_cbf` of the last step (m per step), `(num_envs, 2)`.
    #[getter]
    fn executed<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.buffers.executed.bind(py).clone()
    }

    /// The shield's corrections `u_cbf` of the last step (m per step), `(num_envs, 2)`.
    #[getter]
    fn u_cbf<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.buffers.u_cbf.bind(py).clone()
    }

    /// Barrier values before the last step.
    #[getter]
    fn barrier<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.buffers.barrier.bind(py).clone()
    }

    /// CBF-QP slack of the last step.
    #[getter]
    fn slack<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.buffers.slack.bind(py).clone()
    }

    /// Where the shield changed the action at the last step.
    #[getter]
    fn intervened<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.buffers.intervened.bind(py).clone()
    }

    /// Resets every environment (re-seeding the run if `seed` is given) and writes the first
    /// observations into `obs`; with `fresh`, into a new `obs` array, leaving the one returned
    /// before untouched.
    #[pyo3(signature = (seed = None, *, fresh = false))]
    fn reset(&mut self, py: Python<'_>, seed: Option<u64>, fresh: bool) -> PyResult<()> {
        if fresh {
            let (n, dim) = (self.inner.len(), self.inner.obs_dim());
            self.buffers.obs = zeros2(py, n, dim);
        }
        let result = {
            let mut lock = write_lock(py, &self.buffers.obs, "obs")?;
            let obs = flat(&mut lock, "obs")?;
            let batch = &mut self.inner;
            py.detach(|| batch.reset(seed, obs))
        };
        if result.is_err() && fresh {
            self.buffers.obs = zeros2(py, self.inner.len(), self.inner.obs_dim());
        }
        result.map_err(Failure::Batch)?;
        Ok(())
    }

    /// Steps every environment with `actions` (shape `(num_envs, 2)`, multiplied by
    /// `action_scale`), with the GIL released. Returns the statistics of the episodes that
    /// ended at this step, as `(index, dict)` pairs.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<Vec<(usize, Bound<'py, PyDict>)>> {
        let mut finished = Vec::new();
        for (i, s) in self.advance(py, actions, false)? {
            finished.push((i, stats_dict(py, &s)?));
        }
        Ok(finished)
    }

    /// The same step, with the statistics of the episodes that ended as arrays: `None`, or
    /// `(mask, {key: values})`, the mask true for the environments whose episode ended and,
    /// for every key of `EPISODE_KEYS` (`satisfied` as bool, the others as float64), one
    /// value per environment, zero (false) where none ended: a vector environment's info as
    /// Gymnasium lays it out, built without a loop in Python.
    ///
    /// With `fresh`, every buffer is a new array written by this step alone, so the arrays
    /// of earlier steps stay as they were: Gymnasium's `copy=True` without copying.
    #[pyo3(signature = (actions, *, fresh = false))]
    fn step_vector<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
        fresh: bool,
    ) -> PyResult<Option<Ended<'py>>> {
        let finished = self.advance(py, actions, fresh)?;
        if finished.is_empty() {
            return Ok(None);
        }
        let n = self.inner.len();
        let mut mask = vec![false; n];
        for (i, _) in &finished {
            mask[*i] = true;
        }
        let values = PyDict::new(py);
        for (k, key) in sim::EpisodeStats::keys().iter().enumerate() {
            let column = finished.iter().map(|(i, s)| (*i, s.fields()[k].1));
            if *key == "satisfied" {
                let mut v = vec![false; n];
                column.for_each(|(i, x)| v[i] = matches!(x, Stat::Bool(true)));
                values.set_item(key, PyArray1::from_vec(py, v))?;
            } else {
                let mut v = vec![0.0; n];
                column.for_each(|(i, x)| v[i] = stat_f64(x));
                values.set_item(key, PyArray1::from_vec(py, v))?;
            }
        }
        Ok(Some((PyArray1::from_vec(py, mask), values)))
    }

    /// The executed action of the last step in the learner's units, float32:
    /// `clip(u / action_scale, -1, 1)` (the batch's own buffer).
    #[getter]
    fn executed_action<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        self.buffers.executed_action.bind(py).clone()
    }

    /// Starts the next episode of every environment whose episode ended at the last step and
    /// writes its first observation into `obs` (same-step reset, as Stable-Baselines3 expects).
    /// Returns how many were reset.
    fn reset_finished(&mut self, py: Python<'_>) -> PyResult<usize> {
        let mut lock = write_lock(py, &self.buffers.obs, "obs")?;
        let obs = flat(&mut lock, "obs")?;
        let batch = &mut self.inner;
        Ok(py.detach(|| batch.reset_finished(obs)).map_err(Failure::Batch)?)
    }

    /// The episode environment `index` is running.
    fn episode(&self, index: usize) -> Result<u64> {
        self.inner.episode(index).ok_or_else(|| {
            Failure::Input(format!(
                "index {index}: the batch has {} environments",
                self.inner.len()
            ))
        })
    }

    /// Benchmark helper: `steps` batched steps of the Rust loop alone, as `shieldsim batch`
    /// runs it (`Batch::step` into Rust-owned buffers with the info buffers, the ended
    /// episodes taken), cycling through `pool` (action batches of shape `(num_envs, 2)` in the
    /// learner's units, scaled by `action_scale` before timing). Steps this batch's own
    /// environments with the GIL released and returns the wall seconds of the steps, so that
    /// `VectorEnv.step` and the loop it wraps compare in one process on the same environments
    /// (`bench/python_vector_env.py`).
    fn _time_rust_loop(
        &mut self,
        py: Python<'_>,
        pool: Vec<Bound<'_, PyAny>>,
        steps: usize,
    ) -> PyResult<f64> {
        let n = self.inner.len();
        if pool.is_empty() {
            return Err(Failure::Input("pool: expected at least one action batch".into()).into());
        }
        let mut batches = Vec::with_capacity(pool.len());
        for (k, actions) in pool.iter().enumerate() {
            let what = format!("pool[{k}]");
            let a = f64_array(actions, &what)?;
            expect_shape(&a, &[Some(n), Some(2)], &what)?;
            let ro = a.readonly();
            let src = ro.as_slice().map_err(|e| Failure::Input(format!("{what}: {e}")))?;
            finite(src, 2, &what)?;
            batches.push(src.iter().map(|s| s * self.scale).collect::<Vec<f64>>());
        }
        let mut out = sim::batch::Outputs::for_batch(&self.inner);
        let batch = &mut self.inner;
        let (wall, _) =
            py.detach(|| batch.time_steps(&batches, 0, steps, &mut out)).map_err(Failure::Batch)?;
        let wall = wall.as_secs_f64();
        Ok(wall)
    }

    fn __repr__(&self) -> String {
        format!("BatchCore(num_envs={}, targets={})", self.inner.len(), self.targets)
    }
}

/// Reads `actions` into `out` scaled by `scale` when it is a C-contiguous `(n, 2)` array of
/// `T` with every value finite, the same values as the conversion to float64 gives; `false`
/// (with `out` partly written) when it is not such an array.
fn read_scaled<T: Element + Copy + Into<f64>>(
    actions: &Bound<'_, PyAny>,
    n: usize,
    scale: f64,
    out: &mut [f64],
) -> bool {
    let Ok(array) = actions.cast::<PyArray2<T>>() else { return false };
    if array.shape() != [n, 2] {
        return false;
    }
    let Ok(ro) = array.try_readonly() else { return false };
    let Ok(src) = ro.as_slice() else { return false };
    let mut finite = true;
    for (d, &s) in out.iter_mut().zip(src) {
        let v: f64 = s.into();
        finite &= v.is_finite();
        *d = v * scale;
    }
    finite
}

/// A statistic as the float64 the vector environment's info holds.
fn stat_f64(s: Stat) -> f64 {
    match s {
        Stat::Bool(b) => f64::from(u8::from(b)),
        Stat::Real(x) => x,
        Stat::Int(n) => n as f64,
        Stat::Count(n) => n as f64,
    }
}

impl BatchCore {
    /// One step of every environment (into renewed buffers with `fresh`); the episodes that
    /// ended.
    fn advance(
        &mut self,
        py: Python<'_>,
        actions: &Bound<'_, PyAny>,
        fresh: bool,
    ) -> PyResult<Vec<(usize, sim::EpisodeStats)>> {
        let n = self.inner.len();
        // The learner's usual array (float32 or float64, C-contiguous, finite) is read in
        // place in one pass; anything else through numpy, which also names what is wrong.
        let read = read_scaled::<f32>(actions, n, self.scale, &mut self.actions)
            || read_scaled::<f64>(actions, n, self.scale, &mut self.actions);
        if !read {
            let a = f64_array(actions, "actions")?;
            expect_shape(&a, &[Some(n), Some(2)], "actions")?;
            let ro = a.readonly();
            let src = ro.as_slice().map_err(|e| Failure::Input(format!("actions: {e}")))?;
            finite(src, 2, "actions")?;
            for (d, s) in self.actions.iter_mut().zip(src) {
                *d = s * self.scale;
            }
        }
        if fresh {
            // Arrays no earlier return can see: the spare set when Python has let go of it
            // (the usual loop keeps only the last step's), new zeroed ones otherwise.
            let dim = self.inner.obs_dim();
            let next = match self.spare.take() {
                Some(b) if b.unshared(py) => b,
                _ => Buffers::zeros(py, n, dim),
            };
            self.spare = Some(std::mem::replace(&mut self.buffers, next));
        }
        let result = self.write_step(py);
        if result.is_err() && fresh {
            self.buffers = Buffers::zeros(py, n, self.inner.obs_dim());
        }
        result?;
        Ok(self.inner.take_finished())
    }

    /// Steps the batch with the scaled actions into the current buffers.
    fn write_step(&mut self, py: Python<'_>) -> PyResult<()> {
        let b = &self.buffers;
        let mut obs = write_lock(py, &b.obs, "obs")?;
        let mut rew = write_lock(py, &b.rewards, "rewards")?;
        let mut term = write_lock(py, &b.terminated, "terminated")?;
        let mut trunc = write_lock(py, &b.truncated, "truncated")?;
        let mut exe = write_lock(py, &b.executed, "executed")?;
        let mut cbf = write_lock(py, &b.u_cbf, "u_cbf")?;
        let mut bar = write_lock(py, &b.barrier, "barrier")?;
        let mut slack = write_lock(py, &b.slack, "slack")?;
        let mut inter = write_lock(py, &b.intervened, "intervened")?;
        let mut act = write_lock(py, &b.executed_action, "executed_action")?;
        let (obs, rewards) = (flat(&mut obs, "obs")?, flat(&mut rew, "rewards")?);
        let (terminated, truncated) =
            (flat(&mut term, "terminated")?, flat(&mut trunc, "truncated")?);
        let (executed, u_cbf) = (flat(&mut exe, "executed")?, flat(&mut cbf, "u_cbf")?);
        let (barrier, slack) = (flat(&mut bar, "barrier")?, flat(&mut slack, "slack")?);
        let intervened = flat(&mut inter, "intervened")?;
        let executed_action = flat(&mut act, "executed_action")?;
        let (batch, actions, scale) = (&mut self.inner, &self.actions, self.scale);
        py.detach(|| {
            let info = InfoBuffers { executed: &mut *executed, u_cbf, barrier, slack, intervened };
            let out = StepBuffers { obs, rewards, terminated, truncated, info: Some(info) };
            batch.step(actions, out)?;
            for (a, u) in executed_action.iter_mut().zip(executed.iter()) {
                *a = (u / scale).clamp(-1.0, 1.0) as f32;
            }
            Ok(())
        })
        .map_err(Failure::Batch)?;
        Ok(())
    }
}
