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

/// Where a batched step reads each environment's action (m per step).
pub trait Actions: Sync {
    /// How many values it holds: two per environment.
    fn values(&self) -> usize;
    /// Environment `k`'s action; `k` is below `values() / 2`.
    fn action(&self, k: usize) -> Vec2;
}

impl Actions for [f64] {
    fn values(&self) -> usize {
        self.len()
    }

    fn action(&self, k: usize) -> Vec2 {
        Vec2::new(self[2 * k], self[2 * k + 1])
    }
}

/// Actions in a learner's units, `values[2k..2k + 2] * scale` m per step for environment `k`
/// (converted to f64 before the product).
#[derive(Debug, Clone, Copy)]
pub struct Scaled<'a, T> {
    /// Two values per environment.
    pub values: &'a [T],
    /// One unit, m per step.
    pub scale: f64,
}

impl<T: Copy + Into<f64> + Sync> Actions for Scaled<'_, T> {
    fn values(&self) -> usize {
        self.values.len()
    }

    fn action(&self, k: usize) -> Vec2 {
        let (x, y): (f64, f64) = (self.values[2 * k].into(), self.values[2 * k + 1].into());
        Vec2::new(x * self.scale, y * self.scale)
    }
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
    /// Whether some slot may hold statistics not yet taken: set by a step that ended an
    /// episode (or failed part-way), cleared by [`Batch::take_finished`], which skips the scan
    /// of every slot when it is clear (the usual step, where no episode ends).
    unclaimed: bool,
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
    /// Executed actions in the learner's units, two per environment.
    pub executed_action: Vec<f32>,
    /// One learner's action unit, m per step (1 unless set).
    pub action_scale: f64,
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
            executed_action: vec![0.0; 2 * n],
            action_scale: 1.0,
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
                executed_action: &mut self.executed_action,
                action_scale: self.action_scale,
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
    /// The executed action in the learner's units, `clip(u / action_scale, -1, 1)` as
    /// float32 (what a Gymnasium action space of `[-1, 1]` holds).
    pub executed_action: &'a mut [f32],
    /// One learner's action unit, m per step.
    pub action_scale: f64,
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
            Some(info) => {
                let action_scale = info.action_scale;
                Either::Left(
                    info.executed
                        .par_chunks_mut(2 * n)
                        .zip(info.u_cbf.par_chunks_mut(2 * n))
                        .zip(info.barrier.par_chunks_mut(n))
                        .zip(info.slack.par_chunks_mut(n))
                        .zip(info.intervened.par_chunks_mut(n))
                        .zip(info.executed_action.par_chunks_mut(2 * n))
                        .map(
                            move |(
                                ((((executed, u_cbf), barrier), slack), intervened),
                                learner,
                            )| {
                                Some(InfoBuffers {
                                    executed,
                                    u_cbf,
                                    barrier,
                                    slack,
                                    intervened,
                                    executed_action: learner,
                                    action_scale,
                                })
                            },
                        ),
                )
            }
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
        let learner = |v: f64| (v / self.action_scale).clamp(-1.0, 1.0) as f32;
        self.executed_action[2 * k..2 * k + 2].copy_from_slice(&[learner(u.x), learner(u.y)]);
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
        Ok(Batch { slots, seed, pool, obs_dim: scenario.obs_dim(), unclaimed: false })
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
        self.step_with(actions, out)
    }

    /// [`Batch::step`] with the actions read from `actions` where each environment's work runs
    /// (a learner's float32 array scaled to m per step, say) instead of from a copy made first.
    pub fn step_with<A: Actions + ?Sized>(
        &mut self,
        actions: &A,
        out: StepBuffers<'_>,
    ) -> Result<(), BatchError> {
        self.check("actions", actions.values(), 2)?;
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
            self.check("executed actions in learner units", info.executed_action.len(), 2)?;
        }
        let (seed, dim) = (self.seed, self.obs_dim);
        let StepBuffers { obs, rewards, terminated, truncated, info } = out;
        let body = |first: usize,
                    slots: &mut [Slot],
                    obs: &mut [f64],
                    rewards: &mut [f64],
                    terminated: &mut [bool],
                    truncated: &mut [bool],
                    mut info: Option<InfoBuffers<'_>>|
         -> Result<usize, BatchError> {
            let mut ended = 0;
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
                    let u = actions.action(first + k);
                    let (r, done) = slot.env.step(u).map_err(fail)?;
                    rewards[k] = r;
                    truncated[k] = done;
                    if done {
                        slot.finished = Some(slot.env.finish().map_err(fail)?);
                        slot.needs_reset = true;
                        ended += 1;
                    }
                }
                observe(&slot.env, &mut obs[k * dim..(k + 1) * dim]);
                if let Some(info) = &mut info {
                    info.write(k, &slot.env);
                }
            }
            Ok(ended)
        };
        // Set while the work runs: a panic in it (a debug assertion) leaves it set, and so do
        // the episodes it may have ended.
        let before = std::mem::replace(&mut self.unclaimed, true);
        let slots = &mut self.slots;
        // A batch of one chunk runs on the calling thread: waking the pool costs more.
        let ended = if slots.len() <= CHUNK {
            body(0, slots, obs, rewards, terminated, truncated, info)
        } else {
            let infos = InfoBuffers::par_pieces(info, CHUNK, slots.len().div_ceil(CHUNK));
            self.pool.install(|| {
                slots
                    .par_chunks_mut(CHUNK)
                    .enumerate()
                    .zip(obs.par_chunks_mut(CHUNK * dim))
                    .zip(rewards.par_chunks_mut(CHUNK))
                    .zip(terminated.par_chunks_mut(CHUNK))
                    .zip(truncated.par_chunks_mut(CHUNK))
                    .zip(infos)
                    .map(|((((((c, s), o), r), te), tr), i)| body(c * CHUNK, s, o, r, te, tr, i))
                    .try_reduce(|| 0, |a, b| Ok(a + b))
            })
        };
        // A failed step may have ended episodes in the chunks that ran.
        self.unclaimed = before || ended.as_ref().map_or(true, |&n| n > 0);
        ended.map(|_| ())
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

    /// Statistics of the episodes that ended and were not taken yet (those of the last step,
    /// when it is called after every step), by environment index.
    pub fn take_finished(&mut self) -> Vec<(usize, EpisodeStats)> {
        if !std::mem::replace(&mut self.unclaimed, false) {
            return Vec::new();
        }
        self.slots
            .iter_mut()
            .enumerate()
            .filter_map(|(i, s)| s.finished.take().map(|f| (i, f)))
            .collect()
    }
}
