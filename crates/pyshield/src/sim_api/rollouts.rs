//! `rollout`: the CLI's rollout from Python, with its summary as a dict.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use sim::mcap_log::McapLog;
use sim::{Controller, PolicyFileError, RolloutConfig};

use super::{Actor, Scenario, stats_dict};
use crate::errors::Failure;
use crate::shield_api::parse_mode;

/// Runs `episodes` episodes of a built-in policy or of a policy file, as
/// `shieldsim rollout --json` does, and returns the same summary as a dict (`scenario`
/// defaults to `'case1'`; with `episodes_stats`, one dict per episode, if `per_episode`).
/// `policy_noise` adds Gaussian exploration noise per action axis; a policy file must have
/// been trained on the scenario unless `any_scenario`. `first_episode` starts the range of
/// episodes elsewhere than 0 (a shard; `merge_summaries` adds shards up). With `mcap`, the first
/// `mcap_episodes` episodes go to that MCAP file with the CLI's channels. Ctrl-C stops it
/// within the running episodes and raises `KeyboardInterrupt`.
#[pyfunction]
#[pyo3(signature = (
    scenario = None, *, episodes = 1000, policy = None, shield = "exact", threads = None,
    seed = 0, per_episode = false, mcap = None, mcap_episodes = 1, policy_noise = 0.0,
    any_scenario = false, first_episode = 0
))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn rollout<'py>(
    py: Python<'py>,
    scenario: Option<&Bound<'py, PyAny>>,
    episodes: u64,
    policy: Option<&Bound<'py, PyAny>>,
    shield: &str,
    threads: Option<usize>,
    seed: u64,
    per_episode: bool,
    mcap: Option<PathBuf>,
    mcap_episodes: u64,
    policy_noise: f64,
    any_scenario: bool,
    first_episode: u64,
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
    let (policy, path) = match policy {
        None => (Controller::Builtin(sim::Policy::Random), PathBuf::new()),
        Some(obj) => match obj.cast::<Actor>() {
            Ok(a) => (Controller::Actor(Arc::clone(&a.get().inner)), PathBuf::new()),
            Err(_) => {
                let spec: PathBuf = obj.extract().map_err(|_| {
                    Failure::Input(
                        "policy: give a built-in policy's name, a policy file or an Actor".into(),
                    )
                })?;
                let c = Controller::open(&spec.to_string_lossy()).map_err(Failure::PolicyFile)?;
                (c, spec)
            }
        },
    };
    if let Controller::Actor(actor) = &policy {
        actor
            .check_scenario(&sc, !any_scenario)
            .map_err(|error| Failure::PolicyFile(PolicyFileError { path, error }))?;
    }
    let threads = sim::rollout::threads_or_all(threads);
    let cfg = RolloutConfig {
        episodes,
        first_episode,
        policy,
        policy_noise,
        mode: parse_mode(shield)?,
        threads,
        seed,
        record_episodes: if mcap.is_some() { mcap_episodes } else { 0 },
    };
    let mut log = match &mcap {
        Some(path) => Some(McapLog::create(path, &sc).map_err(Failure::Log)?),
        None => None,
    };
    let stop = AtomicBool::new(false);
    let (result, interrupt) = py.detach(|| {
        std::thread::scope(|s| {
            let worker = s.spawn(|| {
                let logged = Arc::clone(&sc);
                let mut on_records = |k: u64, records: &[sim::env::StepRecord]| match &mut log {
                    Some(log) => log.episode(&logged, k, records, &stop),
                    None => Ok(()),
                };
                sim::rollout::run(sc, &cfg, &|_| {}, &mut on_records, &stop)
            });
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
    if let Some(log) = log {
        log.finish().map_err(Failure::Log)?;
    }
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

/// The summary of shards of one rollout (consecutive ranges of episodes), from their
/// summaries: counts and exact sums added, minima and maxima taken, means derived again
/// (`sim::Summary::merge`).
#[pyfunction]
pub(crate) fn merge_summaries<'py>(
    py: Python<'py>,
    parts: Vec<Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let json = py.import("json")?;
    let mut summaries = Vec::with_capacity(parts.len());
    for (i, p) in parts.iter().enumerate() {
        let text: String = json.call_method1("dumps", (p,))?.extract()?;
        let s: sim::Summary = serde_json::from_str(&text)
            .map_err(|e| Failure::Input(format!("parts[{i}]: not a rollout summary ({e})")))?;
        summaries.push(s);
    }
    let merged = sim::Summary::merge(&summaries).map_err(|e| Failure::Input(e.to_string()))?;
    let text =
        serde_json::to_string(&merged).map_err(|e| Failure::State(format!("summary: {e}")))?;
    Ok(json.call_method1("loads", (text,))?.cast_into::<PyDict>()?)
}
