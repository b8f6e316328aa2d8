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

use rayon::iter::Either;
use rayon::prelude::*;
use shield::{Mode, Vec2};

use crate::env::{Env, EnvError};
use crate::metrics::EpisodeStats;
use crate::scenario::Scenario;

/// Writes the observation of `env` (see the module docs for the layout) into `out`, which holds
/// `3 + 4 * targets` values.
pub fn observe(env: &Env, out: &mut [f64]) {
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
    #[error("environment {index}: {error}")]
    Env {
        /// Which.
        index: usize,
        /// Why.
        error: EnvError,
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
    Pool(rayon::ThreadPoolBuildError),
    /// A count out of range (environments, threads).
    #[error(transparent)]
    Count(#[from] crate::CountError),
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
    /// What the shield did, if wanted.
    pub info: Option<InfoBuffers<'a>>,
}

/// Owned output buffers for a batch of `n` environments: a convenience for Rust callers
/// that do not bring their own (Python brings numpy arrays).
#[derive(Debug, Clone, Default)]
pub struct Outputs {
    /// Observations, `obs_dim` per environment.
    pub obs: Vec<f64>,
    /// Rewards.
    pub rewards: Vec<f64>,
    /// Terminated flags (always false).
    pub terminated: Vec<bool>,
    /// Truncated flags.
    pub truncated: Vec<bool>,
    /// Executed actions, two per environment.
    pub executed: Vec<f64>,
    /// Shield corrections, two per environment.
    pub u_cbf: Vec<f64>,
    /// Barrier values.
    pub barrier: Vec<f64>,
    /// CBF-QP slack.
    pub slack: Vec<f64>,
    /// Interventions.
    pub intervened: Vec<bool>,
}

impl Outputs {
    /// Zeroed buffers sized for `batch`.
    pub fn for_batch(batch: &Batch) -> Outputs {
        let n = batch.len();
        Outputs {
            obs: vec![0.0; n * batch.obs_dim()],
            rewards: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            executed: vec![0.0; 2 * n],
            u_cbf: vec![0.0; 2 * n],
            barrier: vec![0.0; n],
            slack: vec![0.0; n],
            intervened: vec![false; n],
        }
    }

    /// The buffers of one step, with the info buffers if `info`.
    pub fn buffers(&mut self, info: bool) -> StepBuffers<'_> {
        StepBuffers {
            obs: &mut self.obs,
            rewards: &mut self.rewards,
            terminated: &mut self.terminated,
            truncated: &mut self.truncated,
            info: info.then_some(InfoBuffers {
                executed: &mut self.executed,
                u_cbf: &mut self.u_cbf,
                barrier: &mut self.barrier,
                slack: &mut self.slack,
                intervened: &mut self.intervened,
            }),
        }
    }
}

/// What the shield did at one batched step, one entry per environment (two for vectors). An
/// environment that was reset by the step reports zero actions, zero slack and the barrier of
/// its start state.
#[derive(Debug)]
pub struct InfoBuffers<'a> {
    /// The executed action `u_rl + u_cbf`, clipped to `|u| <= u_max` (m per step).
    pub executed: &'a mut [f64],
    /// The shield's correction `u_cbf`.
    pub u_cbf: &'a mut [f64],
    /// The barrier value before the step.
    pub barrier: &'a mut [f64],
    /// The CBF-QP slack.
    pub slack: &'a mut [f64],
    /// Whether the shield changed the action.
    pub intervened: &'a mut [bool],
}

impl<'a> InfoBuffers<'a> {
    /// The pieces of `n` environments each (the last may be shorter) of `info`, as parallel
    /// items: one `None` per piece of `pieces` when there are no info buffers. No allocation.
    fn par_pieces(
        info: Option<InfoBuffers<'a>>,
        n: usize,
        pieces: usize,
    ) -> impl IndexedParallelIterator<Item = Option<InfoBuffers<'a>>> {
        match info {
            Some(InfoBuffers { executed, u_cbf, barrier, slack, intervened }) => Either::Left(
                executed
                    .par_chunks_mut(2 * n)
                    .zip(u_cbf.par_chunks_mut(2 * n))
                    .zip(barrier.par_chunks_mut(n))
                    .zip(slack.par_chunks_mut(n))
                    .zip(intervened.par_chunks_mut(n))
                    .map(|((((executed, u_cbf), barrier), slack), intervened)| {
                        Some(InfoBuffers { executed, u_cbf, barrier, slack, intervened })
                    }),
            ),
            None => Either::Right((0..pieces).into_par_iter().map(|_| None)),
        }
    }

    /// Writes environment `k`'s entry.
    fn write(&mut self, k: usize, env: &Env) {
        let (u, cbf, slack, intervened) = match env.last_report() {
            Some(r) => (env.executed(), r.u_cbf, r.slack, r.intervened),
            None => (Vec2::zeros(), Vec2::zeros(), 0.0, false),
        };
        self.executed[2 * k..2 * k + 2].copy_from_slice(&[u.x, u.y]);
        self.u_cbf[2 * k..2 * k + 2].copy_from_slice(&[cbf.x, cbf.y]);
        self.barrier[k] = env.barrier();
        self.slack[k] = slack;
        self.intervened[k] = intervened;
    }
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
        crate::check_count("environments", n as u64, crate::MAX_ENVS as u64).and_then(|()| {
            crate::check_count("threads", threads as u64, crate::MAX_THREADS as u64)
        })?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(BatchError::Pool)?;
        let env = Env::new(Arc::clone(&scenario), mode)
            .map_err(|error| BatchError::Env { index: 0, error })?;
        let slots = (0..n)
            .map(|i| Slot {
                env: env.clone(),
                index: i as u64,
                episode: 0,
                needs_reset: true,
                finished: None,
            })
            .collect();
        Ok(Batch { slots, seed, pool, obs_dim: scenario.obs_dim() })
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
                        slot.env.reset(seed, slot.index, slot.episode).map_err(|error| {
                            BatchError::Env { index: slot.index as usize, error }
                        })?;
                        slot.needs_reset = false;
                        slot.finished = None;
                        observe(&slot.env, o);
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
        if let Some(info) = &out.info {
            self.check("executed actions", info.executed.len(), 2)?;
            self.check("u_cbf", info.u_cbf.len(), 2)?;
            self.check("barrier", info.barrier.len(), 1)?;
            self.check("slack", info.slack.len(), 1)?;
            self.check("intervened", info.intervened.len(), 1)?;
        }
        let (seed, dim) = (self.seed, self.obs_dim);
        let StepBuffers { obs, rewards, terminated, truncated, info } = out;
        let body = |slots: &mut [Slot],
                    actions: &[f64],
                    obs: &mut [f64],
                    rewards: &mut [f64],
                    terminated: &mut [bool],
                    truncated: &mut [bool],
                    mut info: Option<InfoBuffers<'_>>|
         -> Result<(), BatchError> {
            for (k, slot) in slots.iter_mut().enumerate() {
                let fail = |error| BatchError::Env { index: slot.index as usize, error };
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
                observe(&slot.env, &mut obs[k * dim..(k + 1) * dim]);
                if let Some(info) = &mut info {
                    info.write(k, &slot.env);
                }
            }
            Ok(())
        };
        let slots = &mut self.slots;
        // A batch of one chunk runs on the calling thread: waking the pool costs more.
        if slots.len() <= CHUNK {
            return body(slots, actions, obs, rewards, terminated, truncated, info);
        }
        let infos = InfoBuffers::par_pieces(info, CHUNK, slots.len().div_ceil(CHUNK));
        self.pool.install(|| {
            slots
                .par_chunks_mut(CHUNK)
                .zip(actions.par_chunks(CHUNK * 2))
                .zip(obs.par_chunks_mut(CHUNK * dim))
                .zip(rewards.par_chunks_mut(CHUNK))
                .zip(terminated.par_chunks_mut(CHUNK))
                .zip(truncated.par_chunks_mut(CHUNK))
                .zip(infos)
                .try_for_each(|((((((s, a), o), r), te), tr), i)| body(s, a, o, r, te, tr, i))
        })
    }

    /// Starts the next episode of every environment whose episode ended at the last step, and
    /// writes its first observation into its row of `obs` (other rows are left as they are):
    /// same-step auto-reset, as Stable-Baselines3 expects, instead of `NEXT_STEP`. Returns
    /// how many were reset.
    pub fn reset_finished(&mut self, obs: &mut [f64]) -> Result<usize, BatchError> {
        self.check("observations", obs.len(), self.obs_dim)?;
        let (seed, dim) = (self.seed, self.obs_dim);
        let mut count = 0;
        for (slot, o) in self.slots.iter_mut().zip(obs.chunks_mut(dim)) {
            if slot.needs_reset {
                slot.episode += 1;
                slot.env
                    .reset(seed, slot.index, slot.episode)
                    .map_err(|error| BatchError::Env { index: slot.index as usize, error })?;
                slot.needs_reset = false;
                observe(&slot.env, o);
                count += 1;
            }
        }
        Ok(count)
    }

    /// The episode index environment `i` is running (its RNG stream is `(seed, i, episode)`).
    pub fn episode(&self, i: usize) -> Option<u64> {
        self.slots.get(i).map(|s| s.episode)
    }

    /// The batched loop `shieldsim batch` times: `steps` steps with the action batches of
    /// `pool` in turn from batch `from` on, into `out` with the info buffers, the ended
    /// episodes taken each step. Returns the wall time of the steps and how many episodes
    /// ended. An empty pool is an error (no actions), not a panic.
    pub fn time_steps(
        &mut self,
        pool: &[Vec<f64>],
        from: usize,
        steps: usize,
        out: &mut Outputs,
    ) -> Result<(std::time::Duration, usize), BatchError> {
        let mut finished = 0;
        let start = std::time::Instant::now();
        for k in from..from + steps {
            let actions = pool.get(k % pool.len().max(1)).map_or(&[][..], Vec::as_slice);
            self.step(actions, out.buffers(true))?;
            finished += self.take_finished().len();
        }
        Ok((start.elapsed(), finished))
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
