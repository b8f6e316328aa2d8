//! Rollouts: many episodes of a built-in policy, in parallel, deterministic for any number of
//! threads.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

use rayon::prelude::*;
use shield::Mode;

use crate::env::{Env, EnvError, StepRecord};
use crate::mcap_log::LogError;
use crate::metrics::{EpisodeStats, Summary};
use crate::policy::Policy;
use crate::scenario::Scenario;

/// What to run.
#[derive(Debug, Clone)]
pub struct RolloutConfig {
    /// Episodes.
    pub episodes: u64,
    /// Policy.
    pub policy: Policy,
    /// Shield mode.
    pub mode: Mode,
    /// Worker threads (the rollout owns its pool).
    pub threads: usize,
    /// Seed: episode `k` uses the stream `(seed, k, 0)`.
    pub seed: u64,
    /// Keep step records of the first this many episodes (for logs).
    pub record_episodes: u64,
}

/// A finished rollout.
#[derive(Debug, Clone)]
pub struct Rollout {
    /// The summary (with timing).
    pub summary: Summary,
    /// Every episode, in order.
    pub episodes: Vec<EpisodeStats>,
}

/// Episodes a worker takes at a time: the split depends on the input only.
const CHUNK: u64 = 32;
/// Episodes between two progress/log flushes.
const WAVE: u64 = 4096;

/// Why a rollout stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum RolloutError {
    /// An environment failed.
    #[error("episode {episode}: {error}")]
    Env {
        /// Which episode.
        episode: u64,
        /// Why.
        error: EnvError,
    },
    /// The thread pool could not start.
    #[error("thread pool: {0}")]
    Pool(rayon::ThreadPoolBuildError),
    /// A count out of range (episodes, threads).
    #[error(transparent)]
    Count(#[from] crate::CountError),
    /// The records callback failed (writing a log).
    #[error("writing records: {0}")]
    Records(LogError),
}

/// The worker threads to use: `requested`, or every core the process may use (at most
/// [`MAX_THREADS`](crate::MAX_THREADS)).
pub fn threads_or_all(requested: Option<usize>) -> usize {
    requested.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, |n| n.get().min(crate::MAX_THREADS))
    })
}

/// One episode of environment index `k`.
fn episode(env: &mut Env, cfg: &RolloutConfig, k: u64) -> Result<EpisodeStats, EnvError> {
    env.reset(cfg.seed, k, 0)?;
    loop {
        let u = cfg.policy.act(env);
        let (_, done) = env.step(u)?;
        if done {
            return env.finish();
        }
    }
}

/// What receives the step records of the recorded episodes (`k`, its records), for a log.
pub type OnRecords<'a> = dyn FnMut(u64, &[StepRecord]) -> Result<(), LogError> + 'a;

/// Runs the rollout. `on_progress(done)` is called from worker threads after each episode;
/// `on_records(k, records)` gets the step records of recorded episodes, in episode order;
/// `stop` ends the run early (between waves), with `summary.interrupted` set.
pub fn run(
    scenario: Arc<Scenario>,
    cfg: &RolloutConfig,
    on_progress: &(dyn Fn(u64) + Sync),
    on_records: &mut OnRecords<'_>,
    stop: &AtomicBool,
) -> Result<Rollout, RolloutError> {
    crate::check_count("episodes", cfg.episodes, crate::MAX_EPISODES).and_then(|()| {
        crate::check_count("threads", cfg.threads as u64, crate::MAX_THREADS as u64)
    })?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(cfg.threads)
        .build()
        .map_err(RolloutError::Pool)?;
    let template = Env::new(Arc::clone(&scenario), cfg.mode)
        .map_err(|error| RolloutError::Env { episode: 0, error })?;
    let done = AtomicU64::new(0);
    let start = Instant::now();
    let mut episodes: Vec<EpisodeStats> = Vec::with_capacity(cfg.episodes.min(WAVE) as usize);
    let mut interrupted = false;
    let mut wave_start = 0;
    while wave_start < cfg.episodes {
        if stop.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        let wave_end = (wave_start + WAVE).min(cfg.episodes);
        let chunks: Vec<(u64, u64)> = (wave_start..wave_end)
            .step_by(CHUNK as usize)
            .map(|c| (c, (c + CHUNK).min(wave_end)))
            .collect();
        type Out = (Vec<EpisodeStats>, Vec<(u64, Vec<StepRecord>)>);
        let results: Vec<Result<Out, RolloutError>> = pool.install(|| {
            chunks
                .par_iter()
                .map(|&(a, b)| {
                    let mut env = template.clone();
                    let mut stats = Vec::with_capacity((b - a) as usize);
                    let mut records = Vec::new();
                    for k in a..b {
                        // Stop promptly on Ctrl-C: the episodes done so far are summarised.
                        if stop.load(Ordering::Relaxed) {
                            break;
                        }
                        env.set_recording(k < cfg.record_episodes);
                        let e = episode(&mut env, cfg, k)
                            .map_err(|error| RolloutError::Env { episode: k, error })?;
                        stats.push(e);
                        if let Some(r) = env.records() {
                            records.push((k, r.to_vec()));
                        }
                        on_progress(done.fetch_add(1, Ordering::Relaxed) + 1);
                    }
                    Ok((stats, records))
                })
                .collect()
        });
        for r in results {
            let (stats, records) = r?;
            episodes.extend(stats);
            for (k, rec) in records {
                on_records(k, &rec).map_err(RolloutError::Records)?;
            }
        }
        wave_start = wave_end;
        if stop.load(Ordering::Relaxed) {
            interrupted = episodes.len() < cfg.episodes as usize;
            break;
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let mut summary = Summary::from_episodes(&episodes);
    summary.wall_seconds = wall;
    summary.steps_per_second = if wall > 0.0 { summary.steps as f64 / wall } else { 0.0 };
    summary.threads = cfg.threads;
    summary.seed = cfg.seed;
    summary.scenario = scenario.name.clone();
    summary.shield = cfg.mode.to_string();
    summary.policy = cfg.policy.name().to_owned();
    if cfg.mode == Mode::Exact {
        summary.guarantee =
            if scenario.limitations.is_empty() { "proven" } else { "best-effort" }.to_owned();
        summary.limitations = scenario.limitations.iter().map(|l| l.reason.clone()).collect();
    } else {
        summary.guarantee = "none".to_owned();
    }
    summary.interrupted = interrupted;
    Ok(Rollout { summary, episodes })
}
