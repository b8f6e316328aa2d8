//! Rollouts: many episodes of a built-in policy or a trained actor, in parallel,
//! deterministic for any number of threads.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

use rand::RngExt;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use shield::{Mode, Vec2};

use crate::actor::{ACTION_DIM, Actor, ActorError, Workspace};
use crate::env::{Env, EnvError, StepRecord};
use crate::mcap_log::LogError;
use crate::metrics::{EpisodeStats, Summary};
use crate::policy::Controller;
use crate::scenario::Scenario;

/// What to run.
#[derive(Debug, Clone)]
pub struct RolloutConfig {
    /// Episodes.
    pub episodes: u64,
    /// The index of the first episode: the rollout runs episodes `first_episode..first_episode
    /// + episodes`, so that a large one can be split into shards whose summaries merge
    /// ([`Summary::merge`]).
    pub first_episode: u64,
    /// What chooses the actions.
    pub policy: Controller,
    /// Standard deviation of Gaussian noise added to each axis of the action, in the
    /// learner's action units (fractions of `u_max`), drawn from the episode's stream; an
    /// actor's noisy action is clipped to its action bounds. 0 for none.
    pub policy_noise: f64,
    /// Shield mode.
    pub mode: Mode,
    /// Worker threads (the rollout owns its pool).
    pub threads: usize,
    /// Seed: episode `k` uses the stream `(seed, k, 0)`.
    pub seed: u64,
    /// Keep step records of the first this many episodes of the range (for logs).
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
    /// The actor does not fit the scenario.
    #[error("policy: {0}")]
    Policy(ActorError),
    /// A range of episodes past the last index.
    #[error("first episode {0}: the range of episodes ends past 2^64")]
    Range(u64),
    /// Policy noise that is not a number >= 0.
    #[error("policy noise = {0}: expected a finite standard deviation >= 0")]
    Noise(f64),
}

/// The worker threads to use: `requested`, or every core the process may use (at most
/// [`MAX_THREADS`](crate::MAX_THREADS)).
pub fn threads_or_all(requested: Option<usize>) -> usize {
    requested.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, |n| n.get().min(crate::MAX_THREADS))
    })
}

/// A draw of `N(0, std^2)` from the episode's stream.
fn gauss(env: &mut Env, std: f64) -> f64 {
    std * env.rng().sample::<f64, _>(StandardNormal)
}

/// One episode of environment index `k` under a built-in policy.
fn episode(
    env: &mut Env,
    policy: crate::Policy,
    noise: f64,
    k: u64,
    seed: u64,
) -> Result<EpisodeStats, EnvError> {
    env.reset(seed, k, 0)?;
    let u_max = env.scenario().u_max;
    loop {
        let mut u = policy.act(env);
        if noise > 0.0 {
            u += Vec2::new(gauss(env, noise), gauss(env, noise)) * u_max;
        }
        let (_, done) = env.step(u)?;
        if done {
            return env.finish();
        }
    }
}

/// Episodes `a..b` under an actor, stepped together so that its matrix products take every
/// live environment at once. Each environment keeps its own stream, and a row's action does
/// not depend on the batch, so the results are those of one episode at a time.
fn actor_episodes(
    template: &Env,
    cfg: &RolloutConfig,
    actor: &Actor,
    (a, b): (u64, u64),
    mut finished: impl FnMut(u64, &Env, EpisodeStats),
) -> Result<(), RolloutError> {
    let fail = |k: u64| move |error| RolloutError::Env { episode: k, error };
    let mut envs = Vec::with_capacity((b - a) as usize);
    for k in a..b {
        let mut env = template.clone();
        env.set_recording(k - cfg.first_episode < cfg.record_episodes);
        env.reset(cfg.seed, k, 0).map_err(fail(k))?;
        envs.push((k, env));
    }
    let d = actor.info().obs_dim();
    let (lo, hi) = (actor.info().action_low, actor.info().action_high);
    let u_max = template.scenario().u_max;
    let mut ws = Workspace::default();
    let (mut row, mut obs, mut act) = (vec![0.0; d], Vec::new(), Vec::new());
    while !envs.is_empty() {
        obs.clear();
        for (_, env) in &envs {
            crate::batch::observe(env, &mut row);
            obs.extend(row.iter().map(|&x| x as f32));
        }
        act.resize(envs.len() * ACTION_DIM, 0.0);
        actor.act(&obs, &mut act, &mut ws);
        let mut live = Vec::with_capacity(envs.len());
        for (i, (k, mut env)) in envs.drain(..).enumerate() {
            let mut u = [f64::from(act[2 * i]), f64::from(act[2 * i + 1])];
            if cfg.policy_noise > 0.0 {
                for (j, v) in u.iter_mut().enumerate() {
                    *v = (*v + gauss(&mut env, cfg.policy_noise))
                        .clamp(f64::from(lo[j]), f64::from(hi[j]));
                }
            }
            let (_, done) = env.step(Vec2::new(u[0], u[1]) * u_max).map_err(fail(k))?;
            if done {
                let stats = env.finish().map_err(fail(k))?;
                finished(k, &env, stats);
            } else {
                live.push((k, env));
            }
        }
        envs = live;
    }
    Ok(())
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
    if !(cfg.policy_noise.is_finite() && cfg.policy_noise >= 0.0) {
        return Err(RolloutError::Noise(cfg.policy_noise));
    }
    if let Controller::Actor(actor) = &cfg.policy {
        actor.check_scenario(&scenario, false).map_err(RolloutError::Policy)?;
    }
    let template = Env::new(Arc::clone(&scenario), cfg.mode)
        .map_err(|error| RolloutError::Env { episode: 0, error })?;
    let done = AtomicU64::new(0);
    let start = Instant::now();
    let mut episodes: Vec<EpisodeStats> = Vec::with_capacity(cfg.episodes.min(WAVE) as usize);
    let mut interrupted = false;
    let first = cfg.first_episode;
    let end = first.checked_add(cfg.episodes).ok_or(RolloutError::Range(first))?;
    let mut wave_start = first;
    while wave_start < end {
        if stop.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        let wave_end = (wave_start + WAVE).min(end);
        let chunks: Vec<(u64, u64)> = (wave_start..wave_end)
            .step_by(CHUNK as usize)
            .map(|c| (c, (c + CHUNK).min(wave_end)))
            .collect();
        type Out = (Vec<EpisodeStats>, Vec<(u64, Vec<StepRecord>)>);
        let results: Vec<Result<Out, RolloutError>> = pool.install(|| {
            chunks
                .par_iter()
                .map(|&(a, b)| {
                    let mut stats = Vec::with_capacity((b - a) as usize);
                    let mut records = Vec::new();
                    let mut finished = |k: u64, env: &Env, e: EpisodeStats| {
                        stats.push(e);
                        if let Some(r) = env.records() {
                            records.push((k, r.to_vec()));
                        }
                        on_progress(done.fetch_add(1, Ordering::Relaxed) + 1);
                    };
                    match &cfg.policy {
                        // Stop promptly on Ctrl-C: the episodes done so far are summarised.
                        Controller::Actor(_) if stop.load(Ordering::Relaxed) => {}
                        Controller::Actor(actor) => {
                            actor_episodes(&template, cfg, actor, (a, b), &mut finished)?;
                        }
                        Controller::Builtin(policy) => {
                            let mut env = template.clone();
                            for k in a..b {
                                if stop.load(Ordering::Relaxed) {
                                    break;
                                }
                                env.set_recording(k - first < cfg.record_episodes);
                                let e = episode(&mut env, *policy, cfg.policy_noise, k, cfg.seed)
                                    .map_err(|error| RolloutError::Env { episode: k, error })?;
                                finished(k, &env, e);
                            }
                        }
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
    let mut summary = Summary::from_episodes(&episodes, first);
    summary.wall_seconds = wall;
    summary.steps_per_second = if wall > 0.0 { summary.steps as f64 / wall } else { 0.0 };
    summary.threads = cfg.threads;
    summary.seed = cfg.seed;
    summary.scenario = scenario.name.clone();
    summary.shield = cfg.mode.to_string();
    summary.policy = cfg.policy.name().to_owned();
    summary.policy_noise = cfg.policy_noise;
    summary.guarantee = shield::guarantee::reported(cfg.mode, &scenario.limitations).to_owned();
    if cfg.mode == Mode::Exact {
        summary.limitations = scenario.limitations.iter().map(|l| l.reason.clone()).collect();
    }
    summary.interrupted = interrupted;
    Ok(Rollout { summary, episodes })
}
