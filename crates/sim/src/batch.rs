//! N environments stepped together, in parallel, into caller-provided buffers.
//!
//! The observation of one environment (`obs_dim() = 3 + 4 * targets` values) is: agent `x, y`;
//! for each target in table order its centre `x, y` and measured velocity `vx, vy`; then the
//! time left as a fraction of the horizon.
//!
//! Auto-reset follows Gymnasium 1.x `AutoresetMode.NEXT_STEP`: the step that ends an episode
//! returns `truncated = true` with the episode's last observation; the *next* step of that
//! environment ignores its action, starts the next episode and returns its first observation
//! with reward 0 and both flags false.
//!
//! Environment `i` runs its episodes `0, 1, 2, ...` on the streams `(seed, i, episode)`;
//! environments are split into fixed chunks of work, so results are bit-identical for any
//! number of threads.

use std::sync::Arc;

use rayon::prelude::*;
use shield::{Mode, Vec2};

use crate::env::{Env, EnvError};
use crate::metrics::EpisodeStats;
use crate::scenario::Scenario;

/// Environments per unit of parallel work.
const CHUNK: usize = 64;

/// Per-environment bookkeeping beside its [`Env`].
#[derive(Debug, Clone)]
struct Slot {
    env: Env,
    index: u64,
    episode: u64,
    needs_reset: bool,
    finished: Option<EpisodeStats>,
}

/// A batch of environments.
#[derive(Debug)]
pub struct Batch {
    slots: Vec<Slot>,
    seed: u64,
    pool: rayon::ThreadPool,
    obs_dim: usize,
}

/// Errors of a batch.
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    /// An environment failed.
    #[error("environment {index}: {source}")]
    Env {
        /// Which.
        index: usize,
        /// Why.
        source: EnvError,
    },
    /// A buffer of the wrong length.
    #[error("{what}: expected {expected} values, got {got}")]
    Shape {
        /// Which buffer.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// The thread pool could not start.
    #[error("thread pool: {0}")]
    Pool(#[from] rayon::ThreadPoolBuildError),
}

/// Output buffers of one batched step (one entry per environment; `obs` holds `obs_dim` values
/// per environment).
#[derive(Debug)]
pub struct StepBuffers<'a> {
    /// Observations.
    pub obs: &'a mut [f64],
    /// Rewards.
    pub rewards: &'a mut [f64],
    /// Always false: episodes end by time only.
    pub terminated: &'a mut [bool],
    /// True on the last step of an episode.
    pub truncated: &'a mut [bool],
}

impl Batch {
    /// `n` environments of `scenario` with `mode`, on a pool of `threads` threads.
    pub fn new(
        scenario: Arc<Scenario>,
        n: usize,
        mode: Mode,
        seed: u64,
        threads: usize,
    ) -> Result<Batch, BatchError> {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads.max(1)).build()?;
        let env = Env::new(Arc::clone(&scenario), mode)
            .map_err(|source| BatchError::Env { index: 0, source })?;
        let slots = (0..n)
            .map(|i| Slot {
                env: env.clone(),
                index: i as u64,
                episode: 0,
                needs_reset: true,
                finished: None,
            })
            .collect();
        Ok(Batch { slots, seed, pool, obs_dim: 3 + 4 * scenario.targets.len() })
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Whether the batch is empty.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// Values per observation.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// The environments.
    pub fn envs(&self) -> impl Iterator<Item = &Env> {
        self.slots.iter().map(|s| &s.env)
    }

    fn check(&self, what: &'static str, got: usize, per_env: usize) -> Result<(), BatchError> {
        let expected = self.slots.len() * per_env;
        if got == expected { Ok(()) } else { Err(BatchError::Shape { what, expected, got }) }
    }

    fn observe(env: &Env, out: &mut [f64]) {
        let x = env.agent();
        out[0] = x.x;
        out[1] = x.y;
        for (k, t) in env.targets().iter().enumerate() {
            out[2 + 4 * k..6 + 4 * k].copy_from_slice(&[
                t.position.x,
                t.position.y,
                t.velocity.x,
                t.velocity.y,
            ]);
        }
        let h = f64::from(env.scenario().horizon);
        out[out.len() - 1] = (h - f64::from(env.t())) / h;
    }

    /// Resets every environment (seeding the run with `seed` if given) and writes the first
    /// observations.
    pub fn reset(&mut self, seed: Option<u64>, obs: &mut [f64]) -> Result<(), BatchError> {
        self.check("observations", obs.len(), self.obs_dim)?;
        if let Some(s) = seed {
            self.seed = s;
            for slot in &mut self.slots {
                slot.episode = 0;
            }
        }
        let (seed, dim) = (self.seed, self.obs_dim);
        let slots = &mut self.slots;
        self.pool.install(|| {
            slots.par_chunks_mut(CHUNK).zip(obs.par_chunks_mut(CHUNK * dim)).try_for_each(
                |(slots, obs)| {
                    for (slot, o) in slots.iter_mut().zip(obs.chunks_mut(dim)) {
                        slot.env.reset(seed, slot.index, slot.episode).map_err(|source| {
                            BatchError::Env { index: slot.index as usize, source }
                        })?;
                        slot.needs_reset = false;
                        slot.finished = None;
                        Self::observe(&slot.env, o);
                    }
                    Ok(())
                },
            )
        })
    }

    /// Steps every environment with `actions` (2 values each), writing into `out`.
    pub fn step(&mut self, actions: &[f64], out: StepBuffers<'_>) -> Result<(), BatchError> {
        self.check("actions", actions.len(), 2)?;
        self.check("observations", out.obs.len(), self.obs_dim)?;
        self.check("rewards", out.rewards.len(), 1)?;
        self.check("terminated", out.terminated.len(), 1)?;
        self.check("truncated", out.truncated.len(), 1)?;
        let (seed, dim) = (self.seed, self.obs_dim);
        let StepBuffers { obs, rewards, terminated, truncated } = out;
        let body = |slots: &mut [Slot],
                    actions: &[f64],
                    obs: &mut [f64],
                    rewards: &mut [f64],
                    terminated: &mut [bool],
                    truncated: &mut [bool]|
         -> Result<(), BatchError> {
            for (k, slot) in slots.iter_mut().enumerate() {
                let fail = |source| BatchError::Env { index: slot.index as usize, source };
                terminated[k] = false;
                if slot.needs_reset {
                    slot.episode += 1;
                    slot.env.reset(seed, slot.index, slot.episode).map_err(fail)?;
                    slot.needs_reset = false;
                    rewards[k] = 0.0;
                    truncated[k] = false;
                } else {
                    let u = Vec2::new(actions[2 * k], actions[2 * k + 1]);
                    let (r, done) = slot.env.step(u).map_err(fail)?;
                    rewards[k] = r;
                    truncated[k] = done;
                    if done {
                        slot.finished = Some(slot.env.finish().map_err(fail)?);
                        slot.needs_reset = true;
                    }
                }
                Self::observe(&slot.env, &mut obs[k * dim..(k + 1) * dim]);
            }
            Ok(())
        };
        let slots = &mut self.slots;
        // A batch of one chunk runs on the calling thread: waking the pool costs more.
        if slots.len() <= CHUNK {
            return body(slots, actions, obs, rewards, terminated, truncated);
        }
        self.pool.install(|| {
            slots
                .par_chunks_mut(CHUNK)
                .zip(actions.par_chunks(CHUNK * 2))
                .zip(obs.par_chunks_mut(CHUNK * dim))
                .zip(rewards.par_chunks_mut(CHUNK))
                .zip(terminated.par_chunks_mut(CHUNK))
                .zip(truncated.par_chunks_mut(CHUNK))
                .try_for_each(|(((((s, a), o), r), te), tr)| body(s, a, o, r, te, tr))
        })
    }

    /// Statistics of episodes that ended at the last step, by environment index.
    pub fn take_finished(&mut self) -> Vec<(usize, EpisodeStats)> {
        self.slots
            .iter_mut()
            .enumerate()
            .filter_map(|(i, s)| s.finished.take().map(|f| (i, f)))
            .collect()
    }
}
