//! `BatchCore`: many environments stepped together in Rust with the GIL released, writing
//! into numpy buffers it owns.

use std::sync::Arc;

use numpy::ndarray::{Dimension, IntoDimension, Ix1, Ix2};
use numpy::{
    Element, PyArray, PyArray1, PyArray2, PyArrayDescrMethods, PyArrayMethods, PyReadwriteArray,
    PyUntypedArrayMethods, npyffi,
};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use sim::batch::{Actions, Batch, InfoBuffers, Scaled, StepBuffers};

use sim::metrics::Stat;

use super::{Scenario, stats_dict};
use crate::arrays::{expect_shape, f64_array, finite};
use crate::errors::{Failure, Result};
use crate::shield_api::parse_mode;

/// Buffers of a batch, owned here and handed to Python as numpy arrays written in place.
struct Buffers {
    obs: Twin<f64, Ix2>,
    rewards: Twin<f64, Ix1>,
    terminated: Twin<bool, Ix1>,
    truncated: Twin<bool, Ix1>,
    executed: Twin<f64, Ix2>,
    u_cbf: Twin<f64, Ix2>,
    barrier: Twin<f64, Ix1>,
    slack: Twin<f64, Ix1>,
    intervened: Twin<bool, Ix1>,
    /// The executed action in the learner's units, `clip(u / action_scale, -1, 1)`, float32.
    executed_action: Twin<f32, Ix2>,
}

/// One output array: the one the next step writes (`now`) and, after steps into arrays no
/// earlier return can see (`fresh`), the one it replaced, kept to be written again once
/// Python lets go of it.
struct Twin<T, D> {
    now: Py<PyArray<T, D>>,
    spare: Option<Py<PyArray<T, D>>>,
}

/// Whether the batch may write `array` again without anyone seeing it: Python holds no
/// reference to it (a view, an exported buffer or an earlier info dict would hold one) nor a
/// weak reference, and it is still writeable (a user may have made it read-only).
fn reusable<T: Element, D: Dimension>(py: Python<'_>, array: &Py<PyArray<T, D>>) -> bool {
    let bound = array.bind(py);
    // SAFETY: the pointers are the live array object this `Py` holds a reference to, and the
    // caller holds the GIL (the `Python` token), as reading its count and fields requires; the
    // build has a GIL (abi3, no free-threaded Python), so no other thread changes the count
    // while it is read.
    unsafe {
        let fields = &(*bound.as_array_ptr()).fields;
        pyo3::ffi::Py_REFCNT(array.as_ptr()) == 1
            && fields.weakreflist.is_null()
            && (fields.flags & npyffi::NPY_ARRAY_WRITEABLE) != 0
    }
}

/// The bytes `[start, end)` an array of the batch's own holds (they are contiguous).
fn bytes<T: Element, D: Dimension>(py: Python<'_>, array: &Py<PyArray<T, D>>) -> (usize, usize) {
    let bound = array.bind(py);
    let start = bound.data() as usize;
    (start, start + bound.len() * std::mem::size_of::<T>())
}

impl<T: Element, D: Dimension> Twin<T, D> {
    fn new(now: Py<PyArray<T, D>>) -> Twin<T, D> {
        Twin { now, spare: None }
    }

    /// Makes `now` an array no earlier return can see any more. The warmest that qualifies is
    /// taken: `now` itself when Python has dropped it (a loop that does not keep a step's
    /// result), else the spare when Python has dropped that (the usual loop, which keeps the
    /// last step's result until the next returns), else a new array from `make`. Returns the
    /// spare it lets go of, for the caller to drop once the step is over: freeing an array
    /// runs Python code (its weak references' callbacks), which could change the actions
    /// between their checks and the step.
    fn renew(
        &mut self,
        py: Python<'_>,
        make: impl FnOnce() -> Py<PyArray<T, D>>,
    ) -> Option<Py<PyAny>> {
        if reusable(py, &self.now) {
            return None;
        }
        let (next, dropped) = match self.spare.take() {
            Some(spare) if reusable(py, &spare) => (spare, None),
            other => (make(), other.map(Py::into_any)),
        };
        self.spare = Some(std::mem::replace(&mut self.now, next));
        dropped
    }

    /// Whether `[start, end)` shares a byte with either array.
    fn overlaps(&self, py: Python<'_>, (start, end): (usize, usize)) -> bool {
        let hit = |a: &Py<PyArray<T, D>>| {
            let (s, e) = bytes(py, a);
            start < e && s < end
        };
        hit(&self.now) || self.spare.as_ref().is_some_and(hit)
    }
}

/// What Gymnasium's `VectorEnv.step` returns: observations, rewards, terminated, truncated
/// and the info dict.
type GymStep<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyDict>,
);

/// The episodes that ended at a step: a mask over the environments, and their statistics by
/// key, one value per environment (zero where none ended).
type Ended<'py> = (Bound<'py, PyArray1<bool>>, Bound<'py, PyDict>);

/// `num_envs` environments stepped together in Rust on a pool of `threads` threads, with the
/// GIL released. Auto-reset is Gymnasium's `NEXT_STEP`; `reset_finished` gives same-step
/// reset instead. The arrays it returns are its own buffers, rewritten by the next call, or
/// with `fresh` only once Python holds none of them any more.
#[pyclass(module = "pyshield._pyshield")]
pub(crate) struct BatchCore {
    inner: Batch,
    buffers: Buffers,
    scale: f64,
    targets: usize,
    /// True for every environment, read-only: the `_key` mask of the info entries every
    /// environment reports.
    all: Py<PyArray1<bool>>,
    /// The Rust-owned buffers `_time_rust_loop` steps into, kept between calls as
    /// `shieldsim batch` keeps its own (so that no timed step writes fresh pages).
    bench_out: Option<sim::batch::Outputs>,
}

/// Locks one of the batch's own buffers for writing: an error, not a panic, while Python holds
/// a view of it that numpy's borrow checker sees, or has changed its dtype (`a.dtype = ...`
/// reinterprets the data in place, and a slice of the old type would then be wrong).
fn write_lock<'py, T: Element, D: Dimension>(
    py: Python<'py>,
    buffer: &Py<PyArray<T, D>>,
    what: &str,
) -> Result<PyReadwriteArray<'py, T, D>> {
    let array = buffer.bind(py);
    if !array.dtype().is_equiv_to(&numpy::dtype::<T>(py)) {
        return Err(Failure::State(format!(
            "{what}: its dtype was changed to {}; the batch writes only its own {}",
            array.dtype(),
            numpy::dtype::<T>(py)
        )));
    }
    array.clone().try_readwrite().map_err(|e| Failure::State(format!("{what}: {e}")))
}

/// The locked buffer as a flat slice (the batch's buffers are contiguous).
fn flat<'a, T: Element, D: Dimension>(
    lock: &'a mut PyReadwriteArray<'_, T, D>,
    what: &str,
) -> Result<&'a mut [T]> {
    lock.as_slice_mut().map_err(|e| Failure::State(format!("{what}: {e}")))
}

/// A new array of zeros (false) of shape `dims`.
fn zeros<T: Element, D: Dimension>(
    py: Python<'_>,
    dims: impl IntoDimension<Dim = D>,
) -> Py<PyArray<T, D>> {
    PyArray::zeros(py, dims, false).unbind()
}

impl Buffers {
    /// Each array replaced by one no earlier return can see (see [`Twin::renew`]): a
    /// `fresh` step's arrays, Gymnasium's `copy=True` without copying. Returns the arrays let
    /// go of, to be dropped after the step.
    fn renew(&mut self, py: Python<'_>, n: usize, dim: usize) -> Vec<Py<PyAny>> {
        [
            self.obs.renew(py, || zeros(py, [n, dim])),
            self.rewards.renew(py, || zeros(py, n)),
            self.terminated.renew(py, || zeros(py, n)),
            self.truncated.renew(py, || zeros(py, n)),
            self.executed.renew(py, || zeros(py, [n, 2])),
            self.u_cbf.renew(py, || zeros(py, [n, 2])),
            self.barrier.renew(py, || zeros(py, n)),
            self.slack.renew(py, || zeros(py, n)),
            self.intervened.renew(py, || zeros(py, n)),
            self.executed_action.renew(py, || zeros(py, [n, 2])),
        ]
        .into_iter()
        .flatten()
        .collect()
    }

    /// Whether the bytes of `values` share memory with any array of the batch's own (the
    /// learner passed one back as its actions): then they are copied before the step writes.
    fn overlap<T>(&self, py: Python<'_>, values: &[T]) -> bool {
        let start = values.as_ptr() as usize;
        let span = (start, start + std::mem::size_of_val(values));
        self.obs.overlaps(py, span)
            || self.rewards.overlaps(py, span)
            || self.terminated.overlaps(py, span)
            || self.truncated.overlaps(py, span)
            || self.executed.overlaps(py, span)
            || self.u_cbf.overlaps(py, span)
            || self.barrier.overlaps(py, span)
            || self.slack.overlaps(py, span)
            || self.intervened.overlaps(py, span)
            || self.executed_action.overlaps(py, span)
    }

    /// Buffers of `n` environments with `dim` values per observation, all zero.
    fn zeros(py: Python<'_>, n: usize, dim: usize) -> Buffers {
        Buffers {
            obs: Twin::new(zeros(py, [n, dim])),
            rewards: Twin::new(zeros(py, n)),
            terminated: Twin::new(zeros(py, n)),
            truncated: Twin::new(zeros(py, n)),
            executed: Twin::new(zeros(py, [n, 2])),
            u_cbf: Twin::new(zeros(py, [n, 2])),
            barrier: Twin::new(zeros(py, n)),
            slack: Twin::new(zeros(py, n)),
            intervened: Twin::new(zeros(py, n)),
            executed_action: Twin::new(zeros(py, [n, 2])),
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
    ) -> PyResult<BatchCore> {
        if !(action_scale.is_finite() && action_scale > 0.0) {
            return Err(Failure::Parameter(format!(
                "action_scale: {action_scale} must be a positive number"
            ))
            .into());
        }
        let threads = sim::rollout::threads_or_all(threads);
        let inner =
            Batch::new(Arc::clone(&scenario.inner), num_envs, parse_mode(shield)?, seed, threads)
                .map_err(Failure::Batch)?;
        let dim = inner.obs_dim();
        let n = num_envs;
        let buffers = Buffers::zeros(py, n, dim);
        let all = PyArray1::from_vec(py, vec![true; n]);
        all.call_method1(intern!(py, "setflags"), (false,))?;
        Ok(BatchCore {
            inner,
            buffers,
            scale: action_scale,
            targets: scenario.inner.targets.len(),
            all: all.unbind(),
            bench_out: None,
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
        self.buffers.obs.now.bind(py).clone()
    }

    /// Rewards of the last step.
    #[getter]
    fn rewards<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.buffers.rewards.now.bind(py).clone()
    }

    /// Always false: episodes end by time only.
    #[getter]
    fn terminated<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.buffers.terminated.now.bind(py).clone()
    }

    /// True where the last step ended an episode.
    #[getter]
    fn truncated<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.buffers.truncated.now.bind(py).clone()
    }

    /// The executed actions `u_rl + u_cbf` of the last step (m per step), `(num_envs, 2)`.
    #[getter]
    fn executed<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.buffers.executed.now.bind(py).clone()
    }

    /// The shield's corrections `u_cbf` of the last step (m per step), `(num_envs, 2)`.
    #[getter]
    fn u_cbf<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.buffers.u_cbf.now.bind(py).clone()
    }

    /// Barrier values before the last step.
    #[getter]
    fn barrier<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.buffers.barrier.now.bind(py).clone()
    }

    /// CBF-QP slack of the last step.
    #[getter]
    fn slack<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.buffers.slack.now.bind(py).clone()
    }

    /// Where the shield changed the action at the last step.
    #[getter]
    fn intervened<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.buffers.intervened.now.bind(py).clone()
    }

    /// Resets every environment (re-seeding the run if `seed` is given) and writes the first
    /// observations into `obs`; with `fresh`, into an `obs` array Python no longer holds,
    /// leaving the ones returned before untouched.
    #[pyo3(signature = (seed = None, *, fresh = false))]
    fn reset(&mut self, py: Python<'_>, seed: Option<u64>, fresh: bool) -> PyResult<()> {
        if fresh {
            let (n, dim) = (self.inner.len(), self.inner.obs_dim());
            drop(self.buffers.obs.renew(py, || zeros(py, [n, dim])));
        }
        let result = {
            let mut lock = write_lock(py, &self.buffers.obs.now, "obs")?;
            let obs = flat(&mut lock, "obs")?;
            let batch = &mut self.inner;
            py.detach(|| batch.reset(seed, obs))
        };
        if result.is_err() && fresh {
            self.buffers.obs = Twin::new(zeros(py, [self.inner.len(), self.inner.obs_dim()]));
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
    /// With `fresh`, every buffer is an array no earlier return can still see (one Python
    /// has dropped, or a new one), so the arrays of earlier steps stay as they were:
    /// Gymnasium's `copy=True` without copying.
    #[pyo3(signature = (actions, *, fresh = false))]
    fn step_vector<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
        fresh: bool,
    ) -> PyResult<Option<Ended<'py>>> {
        let finished = self.advance(py, actions, fresh)?;
        ended_arrays(py, self.inner.len(), &finished)
    }

    /// `VectorEnv.step` whole: the same step as `step_vector`, returning Gymnasium's
    /// `(obs, rewards, terminated, truncated, info)` with the info dict built here (each
    /// entry with its `_key` mask; `episode_stats`, `satisfied` and `robustness` where an
    /// episode ended), so that a step runs no Python but the call.
    #[pyo3(signature = (actions, *, fresh = false))]
    fn step_gym<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
        fresh: bool,
    ) -> PyResult<GymStep<'py>> {
        let finished = self.advance(py, actions, fresh)?;
        let ended = ended_arrays(py, self.inner.len(), &finished)?;
        let b = &self.buffers;
        let info = PyDict::new(py);
        // Each entry over every environment beside its mask, as Gymnasium's `_add_info` lays
        // them out.
        macro_rules! entry {
            ($key:literal, $buffer:ident) => {
                (
                    intern!(py, $key),
                    intern!(py, concat!("_", $key)),
                    b.$buffer.now.bind(py).clone().into_any(),
                )
            };
        }
        let entries = [
            entry!("u", executed),
            entry!("u_cbf", u_cbf),
            entry!("executed_action", executed_action),
            entry!("barrier", barrier),
            entry!("slack", slack),
            entry!("intervened", intervened),
        ];
        let all = self.all.bind(py);
        for (key, mask, value) in &entries {
            info.set_item(*key, value)?;
            info.set_item(*mask, all)?;
        }
        if let Some((mask, stats)) = ended {
            info.set_item(intern!(py, "episode_stats"), &stats)?;
            info.set_item(intern!(py, "_episode_stats"), &mask)?;
            for (key, key_mask) in [
                (intern!(py, "satisfied"), intern!(py, "_satisfied")),
                (intern!(py, "robustness"), intern!(py, "_robustness")),
            ] {
                let column = stats
                    .get_item(key)?
                    .ok_or_else(|| Failure::State(format!("episode statistics lack {key}")))?;
                info.set_item(key, column)?;
                info.set_item(key_mask, &mask)?;
            }
        }
        Ok((
            b.obs.now.bind(py).clone(),
            b.rewards.now.bind(py).clone(),
            b.terminated.now.bind(py).clone(),
            b.truncated.now.bind(py).clone(),
            info,
        ))
    }

    /// The executed action of the last step in the learner's units, float32:
    /// `clip(u / action_scale, -1, 1)` (the batch's own buffer).
    #[getter]
    fn executed_action<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        self.buffers.executed_action.now.bind(py).clone()
    }

    /// Starts the next episode of every environment whose episode ended at the last step and
    /// writes its first observation into `obs` (same-step reset, as Stable-Baselines3 expects).
    /// Returns how many were reset.
    fn reset_finished(&mut self, py: Python<'_>) -> PyResult<usize> {
        let mut lock = write_lock(py, &self.buffers.obs.now, "obs")?;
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
            batches.push(scaled_copy(actions, n, self.scale, &format!("pool[{k}]"))?);
        }
        let out = self.bench_out.get_or_insert_with(|| sim::batch::Outputs {
            action_scale: self.scale,
            ..sim::batch::Outputs::for_batch(&self.inner)
        });
        let batch = &mut self.inner;
        let (wall, _) =
            py.detach(|| batch.time_steps(&batches, 0, steps, out)).map_err(Failure::Batch)?;
        let wall = wall.as_secs_f64();
        Ok(wall)
    }

    fn __repr__(&self) -> String {
        format!("BatchCore(num_envs={}, targets={})", self.inner.len(), self.targets)
    }
}

/// `actions` as the C-ordered `(n, 2)` array of `T` it is, if it is one; a state error while
/// Rust code elsewhere writes it (another batch's own buffer, stepping in another thread).
fn in_place<'py, T: Element>(
    actions: &Bound<'py, PyAny>,
    n: usize,
) -> Result<Option<numpy::PyReadonlyArray2<'py, T>>> {
    let Ok(array) = actions.cast::<PyArray2<T>>() else { return Ok(None) };
    // Row by row in memory: a Fortran-ordered array is contiguous too, column by column.
    if array.shape() != [n, 2] || !array.is_c_contiguous() {
        return Ok(None);
    }
    array.try_readonly().map(Some).map_err(|e| Failure::State(format!("actions: {e}")))
}

/// Whether every value times `scale` is finite (so the value itself is), in blocks the
/// compiler can vectorise.
fn finite_scaled<T: Copy + Into<f64>>(values: &[T], scale: f64) -> bool {
    values.chunks(64).all(|c| c.iter().fold(true, |ok, &v| ok & (v.into() * scale).is_finite()))
}

/// `actions` converted by numpy to a C-ordered `(n, 2)` float64 array, each value times
/// `scale`, as an owned copy; an input error that names the first value that is not finite,
/// or not once scaled (`what` names the input).
fn scaled_copy(actions: &Bound<'_, PyAny>, n: usize, scale: f64, what: &str) -> Result<Vec<f64>> {
    let a = f64_array(actions, what)?;
    expect_shape(&a, &[Some(n), Some(2)], what)?;
    let ro = a.try_readonly().map_err(|e| Failure::State(format!("{what}: {e}")))?;
    let values = ro.as_slice().map_err(|e| Failure::Input(format!("{what}: {e}")))?;
    finite(values, 2, what)?;
    if let Some(i) = values.iter().position(|v| !(v * scale).is_finite()) {
        return Err(Failure::Input(format!(
            "{what}: value {:?} at row {}, column {} is not a finite number once multiplied by \
             action_scale {scale:?}",
            values[i],
            i / 2,
            i % 2
        )));
    }
    Ok(values.iter().map(|v| v * scale).collect())
}

/// The statistics of the episodes that ended (`finished`, by environment index) laid out
/// over the `n` environments: `None` when none ended, else the mask and, for every key of
/// `EpisodeStats::keys`, one value per environment (`satisfied` as bool, the others as
/// float64), zero (false) where none ended.
fn ended_arrays<'py>(
    py: Python<'py>,
    n: usize,
    finished: &[(usize, sim::EpisodeStats)],
) -> PyResult<Option<Ended<'py>>> {
    if finished.is_empty() {
        return Ok(None);
    }
    let mut mask = vec![false; n];
    for (i, _) in finished {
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
        // The learner's usual array (float32 or float64, C-ordered, finite once scaled) is read
        // in place by the environments' own work; anything else, and an array that shares
        // memory with the batch's own (which the step writes), as a copy made through numpy,
        // which also names what is wrong.
        if let Some(finished) = self.step_in_place::<f32>(py, actions, fresh)? {
            return Ok(finished);
        }
        if let Some(finished) = self.step_in_place::<f64>(py, actions, fresh)? {
            return Ok(finished);
        }
        let copy = scaled_copy(actions, self.inner.len(), self.scale, "actions")?;
        self.step_from(py, &copy[..], fresh)
    }

    /// [`BatchCore::advance`] reading `actions` in place as the array of `T` they are; `None`
    /// (nothing done) when they are not such an array, are not finite once scaled, or share
    /// memory with the batch's own arrays.
    fn step_in_place<T: Element + Copy + Into<f64> + Sync>(
        &mut self,
        py: Python<'_>,
        actions: &Bound<'_, PyAny>,
        fresh: bool,
    ) -> PyResult<Option<Vec<(usize, sim::EpisodeStats)>>> {
        let scale = self.scale;
        let Some(ro) = in_place::<T>(actions, self.inner.len())? else { return Ok(None) };
        let Ok(values) = ro.as_slice() else { return Ok(None) };
        if !finite_scaled(values, scale) || self.buffers.overlap(py, values) {
            return Ok(None);
        }
        self.step_from(py, &Scaled { values, scale }, fresh).map(Some)
    }

    /// [`BatchCore::advance`] once the actions are known to be good.
    fn step_from<A: Actions + ?Sized>(
        &mut self,
        py: Python<'_>,
        actions: &A,
        fresh: bool,
    ) -> PyResult<Vec<(usize, sim::EpisodeStats)>> {
        let n = self.inner.len();
        let let_go =
            if fresh { self.buffers.renew(py, n, self.inner.obs_dim()) } else { Vec::new() };
        let result = self.write_step(py, actions);
        drop(let_go);
        if result.is_err() && fresh {
            self.buffers = Buffers::zeros(py, n, self.inner.obs_dim());
        }
        result?;
        Ok(self.inner.take_finished())
    }

    /// Steps the batch with `actions` into the current buffers.
    fn write_step<A: Actions + ?Sized>(&mut self, py: Python<'_>, actions: &A) -> PyResult<()> {
        let b = &self.buffers;
        let mut obs = write_lock(py, &b.obs.now, "obs")?;
        let mut rew = write_lock(py, &b.rewards.now, "rewards")?;
        let mut term = write_lock(py, &b.terminated.now, "terminated")?;
        let mut trunc = write_lock(py, &b.truncated.now, "truncated")?;
        let mut exe = write_lock(py, &b.executed.now, "executed")?;
        let mut cbf = write_lock(py, &b.u_cbf.now, "u_cbf")?;
        let mut bar = write_lock(py, &b.barrier.now, "barrier")?;
        let mut slack = write_lock(py, &b.slack.now, "slack")?;
        let mut inter = write_lock(py, &b.intervened.now, "intervened")?;
        let mut act = write_lock(py, &b.executed_action.now, "executed_action")?;
        let (obs, rewards) = (flat(&mut obs, "obs")?, flat(&mut rew, "rewards")?);
        let (terminated, truncated) =
            (flat(&mut term, "terminated")?, flat(&mut trunc, "truncated")?);
        let (executed, u_cbf) = (flat(&mut exe, "executed")?, flat(&mut cbf, "u_cbf")?);
        let (barrier, slack) = (flat(&mut bar, "barrier")?, flat(&mut slack, "slack")?);
        let intervened = flat(&mut inter, "intervened")?;
        let executed_action = flat(&mut act, "executed_action")?;
        let (batch, action_scale) = (&mut self.inner, self.scale);
        py.detach(|| {
            let info = InfoBuffers {
                executed,
                u_cbf,
                barrier,
                slack,
                intervened,
                executed_action,
                action_scale,
            };
            let out = StepBuffers { obs, rewards, terminated, truncated, info: Some(info) };
            batch.step_with(actions, out)
        })
        .map_err(Failure::Batch)?;
        Ok(())
    }
}
