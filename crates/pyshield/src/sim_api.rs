//! Scenarios, one environment, a batch of environments stepped in Rust, and rollouts.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use numpy::ndarray::Dimension;
use numpy::{Element, PyArray, PyArray1, PyArray2, PyArrayMethods, PyReadwriteArray};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use shield::{Shape, Vec2};
use sim::batch::{Batch, InfoBuffers, StepBuffers, observe};
use sim::metrics::Stat;
use sim::{EpisodeStats, Policy, RolloutConfig};

use crate::arrays::{expect_shape, f64_array, finite, point};
use crate::errors::{Failure, Result};
use crate::shield_api::{parse_mode, report_dict, vec2};

/// A validated scenario: world, agent, targets, reward, STL spec and horizon.
#[pyclass(module = "pyshield._pyshield", frozen)]
pub(crate) struct Scenario {
    pub(crate) inner: Arc<sim::Scenario>,
}

/// The point `(x, y)` as a tuple.
fn pair(v: Vec2) -> (f64, f64) {
    (v.x, v.y)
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

/// Episode statistics as a dict.
fn stats_dict<'py>(py: Python<'py>, s: &EpisodeStats) -> PyResult<Bound<'py, PyDict>> {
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

/// Observation, reward, whether the horizon was reached, info.
type StepOut<'py> = (Bound<'py, PyArray1<f64>>, f64, bool, Bound<'py, PyDict>);

/// One environment, stepped from Python (the Gymnasium `Env` is built on it).
#[pyclass(module = "pyshield._pyshield")]
pub(crate) struct Env {
    inner: sim::Env,
    names: Vec<String>,
    started: bool,
    done: bool,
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
    #[pyo3(signature = (scenario, shield = "exact"))]
    fn new(scenario: &Scenario, shield: &str) -> Result<Env> {
        let inner = sim::Env::new(Arc::clone(&scenario.inner), parse_mode(shield)?)?;
        let names = scenario.inner.targets.iter().map(|t| t.region.name.clone()).collect();
        Ok(Env { inner, names, started: false, done: false })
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
}

/// `num_envs` environments stepped together in Rust on a pool of `threads` threads, with the
/// GIL released. Auto-reset is Gymnasium's `NEXT_STEP`; `reset_finished` gives same-step
/// reset instead. The arrays it returns are its own buffers, rewritten by every call.
#[pyclass(module = "pyshield._pyshield")]
pub(crate) struct BatchCore {
    inner: Batch,
    buffers: Buffers,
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
        let buffers = Buffers {
            obs: zeros2(py, n, dim),
            rewards: zeros1(py, n),
            terminated: falses(py, n),
            truncated: falses(py, n),
            executed: zeros2(py, n, 2),
            u_cbf: zeros2(py, n, 2),
            barrier: zeros1(py, n),
            slack: zeros1(py, n),
            intervened: falses(py, n),
        };
        Ok(BatchCore {
            inner,
            buffers,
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
    /// observations into `obs`.
    #[pyo3(signature = (seed = None))]
    fn reset(&mut self, py: Python<'_>, seed: Option<u64>) -> PyResult<()> {
        let mut lock = write_lock(py, &self.buffers.obs, "obs")?;
        let obs = flat(&mut lock, "obs")?;
        let batch = &mut self.inner;
        py.detach(|| batch.reset(seed, obs)).map_err(Failure::Batch)?;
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
        let n = self.inner.len();
        let a = f64_array(actions, "actions")?;
        expect_shape(&a, &[Some(n), Some(2)], "actions")?;
        {
            let ro = a.readonly();
            let src = ro.as_slice().map_err(|e| Failure::Input(format!("actions: {e}")))?;
            finite(src, 2, "actions")?;
            for (d, s) in self.actions.iter_mut().zip(src) {
                *d = s * self.scale;
            }
        }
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
        let out = StepBuffers {
            obs: flat(&mut obs, "obs")?,
            rewards: flat(&mut rew, "rewards")?,
            terminated: flat(&mut term, "terminated")?,
            truncated: flat(&mut trunc, "truncated")?,
            info: Some(InfoBuffers {
                executed: flat(&mut exe, "executed")?,
                u_cbf: flat(&mut cbf, "u_cbf")?,
                barrier: flat(&mut bar, "barrier")?,
                slack: flat(&mut slack, "slack")?,
                intervened: flat(&mut inter, "intervened")?,
            }),
        };
        let (batch, actions) = (&mut self.inner, &self.actions);
        py.detach(|| batch.step(actions, out)).map_err(Failure::Batch)?;
        let mut finished = Vec::new();
        for (i, s) in self.inner.take_finished() {
            finished.push((i, stats_dict(py, &s)?));
        }
        Ok(finished)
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

    fn __repr__(&self) -> String {
        format!("BatchCore(num_envs={}, targets={})", self.inner.len(), self.targets)
    }
}

/// Runs `episodes` episodes of a built-in policy, as `shieldsim rollout --json` does, and
/// returns the same summary as a dict (`scenario` defaults to `'case1'`) (with `episodes_stats`, one dict per episode, if
/// `per_episode`). Ctrl-C stops it within the running episodes and raises
/// `KeyboardInterrupt`.
#[pyfunction]
#[pyo3(signature = (
    scenario = None, *, episodes = 1000, policy = "random", shield = "exact", threads = None,
    seed = 0, per_episode = false
))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn rollout<'py>(
    py: Python<'py>,
    scenario: Option<&Bound<'py, PyAny>>,
    episodes: u64,
    policy: &str,
    shield: &str,
    threads: Option<usize>,
    seed: u64,
    per_episode: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let load = |name: &str| sim::Scenario::load(name).map(Arc::new).map_err(Failure::Scenario);
    let sc = match scenario {
        None => load("case1")?,
        Some(obj) => match obj.cast::<Scenario>() {
            Ok(s) => Arc::clone(&s.get().inner),
            Err(_) => {
                let name: String = obj.extract().map_err(|_| {
                    Failure::Input("scenario: give a Scenario, a preset name or a file path".into())
                })?;
                load(&name)?
            }
        },
    };
    let policy: Policy = policy.parse().map_err(Failure::Parameter)?;
    let threads = sim::rollout::threads_or_all(threads);
    let cfg = RolloutConfig {
        episodes,
        policy,
        mode: parse_mode(shield)?,
        threads,
        seed,
        record_episodes: 0,
    };
    let stop = AtomicBool::new(false);
    let (result, interrupt) = py.detach(|| {
        std::thread::scope(|s| {
            let worker =
                s.spawn(|| sim::rollout::run(sc, &cfg, &|_| {}, &mut |_, _| Ok(()), &stop));
            let mut interrupt = None;
            while !worker.is_finished() {
                std::thread::sleep(Duration::from_millis(20));
                if interrupt.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        stop.store(true, Ordering::Relaxed);
                        interrupt = Some(e);
                    }
                }
            }
            (worker.join(), interrupt)
        })
    });
    if let Some(e) = interrupt {
        return Err(e);
    }
    let rollout = result
        .map_err(|_| {
            Failure::State("the rollout thread panicked (a bug: please report it)".into())
        })?
        .map_err(Failure::Rollout)?;
    let json = serde_json::to_string(&rollout.summary)
        .map_err(|e| Failure::State(format!("summary: {e}")))?;
    let summary = py.import("json")?.call_method1("loads", (json,))?.cast_into::<PyDict>()?;
    if per_episode {
        let list = PyList::empty(py);
        for e in &rollout.episodes {
            list.append(stats_dict(py, e)?)?;
        }
        summary.set_item("episodes_stats", list)?;
    }
    Ok(summary)
}
