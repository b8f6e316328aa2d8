//! One environment: the agent, the targets, the disturbance, the reward, the shield in the
//! loop, and the record of the episode that the STL monitor judges at its end.

use std::sync::Arc;

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use shield::{Mode, Report, Shield, TargetState, Vec2};

use crate::metrics::EpisodeStats;
use crate::scenario::{Disturbance, MotionState, Scenario, Start};

/// Errors while running an environment.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnvError {
    /// The shield refused an input (NaN action, ...).
    #[error(transparent)]
    Shield(#[from] shield::Error),
    /// The STL monitor could not judge the episode.
    #[error("monitor: {0}")]
    Monitor(stl::Error),
}

impl From<stl::Error> for EnvError {
    fn from(e: stl::Error) -> Self {
        EnvError::Monitor(e)
    }
}

/// The RNG stream of episode `episode` of environment `env` in a run seeded with `seed`:
/// independent of thread count and batch split. SplitMix64 of the three seeds a PCG-64 (MCG):
/// a small, fast generator of good statistical quality, which is all a simulation needs.
pub fn stream(seed: u64, env: u64, episode: u64) -> Pcg64Mcg {
    let mut z = seed;
    for word in [env, episode] {
        z = splitmix(z ^ splitmix(word));
    }
    Pcg64Mcg::seed_from_u64(z)
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Uniform in the disc of radius `r`, by rejection from the square (no trigonometry: about
/// 1.27 pairs of draws on average).
#[inline]
pub fn in_disc(rng: &mut Pcg64Mcg, r: f64) -> Vec2 {
    loop {
        let p = Vec2::new(2.0 * rng.random::<f64>() - 1.0, 2.0 * rng.random::<f64>() - 1.0);
        if p.norm_squared() <= 1.0 {
            return p * r;
        }
    }
}

/// Appends the membership of the agent at `x` in each target to its signal.
#[inline]
fn sample(signals: &mut [Vec<f64>], scenario: &Scenario, targets: &[TargetState], x: Vec2) {
    for ((column, target), state) in signals.iter_mut().zip(&scenario.targets).zip(targets) {
        column.push(target.region.shape.membership(state.position, x));
    }
}

/// What one step of one environment recorded (for logs).
#[derive(Debug, Clone, PartialEq)]
pub struct StepRecord {
    /// Time before the step.
    pub t: u32,
    /// Agent position before the step.
    pub agent: Vec2,
    /// The learner's action.
    pub u_rl: Vec2,
    /// The action executed: the shield's (with no shield, the learner's), held to `u_max`.
    pub action: Vec2,
    /// The shield's report (its action, barrier, ...).
    pub report: Report,
    /// Region centres before the step.
    pub centres: Vec<Vec2>,
}

/// One environment.
#[derive(Debug, Clone)]
pub struct Env {
    scenario: Arc<Scenario>,
    shield: Shield,
    monitor: stl::Monitor,
    mode: Mode,
    rng: Pcg64Mcg,
    t: u32,
    x: Vec2,
    motion: Vec<MotionState>,
    /// Each deterministic target's centre at every step of the horizon, computed once and
    /// shared by clones: the positions its motion model gives, without the arithmetic.
    tracks: Arc<[Option<Vec<Vec2>>]>,
    targets: Vec<TargetState>,
    agent_trace: Vec<Vec2>,
    /// Each target's membership signal of the agent, one value per sample: the monitor's
    /// columns, kept as the episode runs.
    signals: Vec<Vec<f64>>,
    stats: EpisodeStats,
    record: Option<Vec<StepRecord>>,
    /// The shield's report of the last step, its storage reused from step to step.
    report: Report,
    /// Whether `report` belongs to a step of this episode.
    stepped: bool,
    executed: Vec2,
    barrier: f64,
    /// Whether some region's motion fights back (`Motion::Adversarial`).
    adversarial: bool,
    /// The half-period of this episode's feints by the regions that fight back (0: none;
    /// [`crate::adversary::FEINTS`]).
    feint: u32,
}

impl Env {
    /// A new environment for `scenario`, enforcing with `mode`. Call [`reset`](Self::reset)
    /// before stepping.
    pub fn new(scenario: Arc<Scenario>, mode: Mode) -> Result<Env, EnvError> {
        let config = scenario.shield.with_mode(mode);
        let shield = Shield::new(&scenario.spec, scenario.regions(), config)?;
        let monitor = stl::Monitor::new(&scenario.spec, &scenario.target_names())?;
        let n = scenario.targets.len();
        let h = scenario.horizon as usize;
        let tracks = scenario
            .targets
            .iter()
            .map(|target| match target.motion {
                m if m.is_reactive() => None,
                m => Some((0..=scenario.horizon).map(|t| m.position(t)).collect()),
            })
            .collect();
        Ok(Env {
            shield,
            monitor,
            mode,
            rng: stream(0, 0, 0),
            t: 0,
            x: Vec2::zeros(),
            motion: Vec::with_capacity(n),
            tracks,
            targets: vec![TargetState::default(); n],
            agent_trace: Vec::with_capacity(h + 1),
            signals: vec![Vec::with_capacity(h + 1); n],
            stats: EpisodeStats::default(),
            record: None,
            report: Report::default(),
            stepped: false,
            executed: Vec2::zeros(),
            barrier: f64::NAN,
            adversarial: scenario
                .targets
                .iter()
                .any(|t| matches!(t.motion, crate::scenario::Motion::Adversarial { .. })),
            feint: 0,
            scenario,
        })
    }

    /// Whether to keep a [`StepRecord`] of every step of the next episodes.
    pub fn set_recording(&mut self, on: bool) {
        self.record = on.then(Vec::new);
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The scenario, shared.
    pub fn scenario_arc(&self) -> &Arc<Scenario> {
        &self.scenario
    }

    /// The shield.
    pub fn shield(&self) -> &Shield {
        &self.shield
    }

    /// The shield's report of the last step (`None` right after a reset).
    pub fn last_report(&self) -> Option<&Report> {
        self.stepped.then_some(&self.report)
    }

    /// The action the agent really executed at the last step, before the disturbance: the
    /// shield's action clipped to `|u| <= u_max` (zero right after a reset).
    pub fn executed(&self) -> Vec2 {
        self.executed
    }

    /// The barrier value the shield reported last: at the start state after a reset, before
    /// the executed action after a step.
    pub fn barrier(&self) -> f64 {
        self.barrier
    }

    /// Current time.
    pub fn t(&self) -> u32 {
        self.t
    }

    /// Agent position.
    pub fn agent(&self) -> Vec2 {
        self.x
    }

    /// Region centres and measured velocities.
    pub fn targets(&self) -> &[TargetState] {
        &self.targets
    }

    /// The RNG of the current episode (a random policy draws from it, so a rollout is
    /// reproducible).
    pub fn rng(&mut self) -> &mut Pcg64Mcg {
        &mut self.rng
    }

    /// Starts episode `episode` of environment `index` in a run seeded with `seed`: targets at
    /// their starts, the agent at a feasible start, the shield planned.
    pub fn reset(&mut self, seed: u64, index: u64, episode: u64) -> Result<(), EnvError> {
        self.rng = stream(seed, index, episode);
        let sc = Arc::clone(&self.scenario);
        self.t = 0;
        self.feint =
            crate::adversary::FEINTS[(seed.wrapping_add(index).wrapping_add(episode) % 4) as usize];
        self.motion.clear();
        for target in &sc.targets {
            let state = target.motion.start(&mut self.rng);
            self.motion.push(state);
        }
        for (ts, m) in self.targets.iter_mut().zip(&self.motion) {
            *ts = TargetState { position: m.position, velocity: Vec2::zeros() };
        }
        let centres: Vec<Vec2> = self.motion.iter().map(|m| m.position).collect();
        let mut draws = 0;
        self.x = match sc.start {
            Start::Fixed(p) => {
                draws = 1;
                self.barrier = self.shield.reset(p, &centres, 0)?;
                p
            }
            Start::Sample { around, max_draws } => {
                // The first draw the task can be enforced from; under best effort, failing
                // that, the draw of the largest barrier outside the regions to avoid.
                let best_effort = sc.shield.guarantee == shield::Guarantee::BestEffort;
                let mut found = None;
                let mut best: Option<(f64, Vec2)> = None;
                while draws < max_draws {
                    draws += 1;
                    let p = match around {
                        Some((c, r)) => c + in_disc(&mut self.rng, r),
                        None => Vec2::new(
                            self.rng.random_range(sc.world_min.x..=sc.world_max.x),
                            self.rng.random_range(sc.world_min.y..=sc.world_max.y),
                        ),
                    };
                    let in_world = p.x >= sc.world_min.x
                        && p.x <= sc.world_max.x
                        && p.y >= sc.world_min.y
                        && p.y <= sc.world_max.y;
                    if in_world {
                        let b = self.shield.reset(p, &centres, 0)?;
                        if b >= 0.0 {
                            found = Some((b, p));
                            break;
                        }
                        if best_effort
                            && best.is_none_or(|(w, _)| b > w)
                            && self.shield.start_problem(p).is_none_or(|why| !why.avoided)
                        {
                            best = Some((b, p));
                        }
                    }
                }
                if found.is_none()
                    && let Some((_, p)) = best
                {
                    // The shield was last reset at another draw.
                    found = Some((self.shield.reset(p, &centres, 0)?, p));
                }
                let (b, p) = found.ok_or(shield::Error::InfeasibleStart {
                    draws,
                    hint: if best_effort {
                        format!(
                            "every one lies outside the world or inside a region to avoid \
                             ({}: agent.start); sample elsewhere",
                            sc.start_at
                        )
                    } else {
                        format!(
                            "none of them lets the shield enforce the task of scenario '{}' in \
                             the worst case ({}: agent.start); raise agent.start.max_draws, \
                             sample nearer the first region, loosen the deadlines, or ask for \
                             guarantee = \"best-effort\"",
                            sc.name, sc.start_at
                        )
                    },
                })?;
                self.barrier = b;
                p
            }
        };
        self.agent_trace.clear();
        self.agent_trace.push(self.x);
        for column in &mut self.signals {
            column.clear();
        }
        sample(&mut self.signals, &sc, &self.targets, self.x);
        // Proven: the exact shield, every condition of its proof met, a start it can enforce
        // the task from (a start it must refuse has the barrier -inf).
        let proven_start =
            self.mode == Mode::Exact && self.shield.limitations().is_empty() && self.barrier >= 0.0;
        self.stats = EpisodeStats { start_draws: draws, proven_start, ..EpisodeStats::default() };
        if let Some(r) = &mut self.record {
            r.clear();
        }
        self.stepped = false;
        self.executed = Vec2::zeros();
        Ok(())
    }

    /// One step with the learner's action `u_rl`: shield, disturbance, target motion, reward.
    /// Returns the reward and whether the episode has reached its horizon.
    pub fn step(&mut self, u_rl: Vec2) -> Result<(f64, bool), EnvError> {
        let sc = &*self.scenario;
        self.stepped = false;
        self.shield.filter_into(
            self.x,
            u_rl,
            &self.targets,
            i64::from(self.t),
            &mut self.report,
        )?;
        let report = &self.report;
        let mut u = match self.mode {
            Mode::None => u_rl,
            _ => report.action,
        };
        // The input bound holds whatever the mode (the QP meets it only to solver accuracy).
        // The squares decide first: `sqrt(fl(u_max^2)) = u_max`, so an action they pass has
        // `|u| <= u_max`, and one they stop is measured without overflow before it is scaled.
        if u.norm_squared() > sc.u_max * sc.u_max {
            let n = shield::robust_norm(u);
            if n > sc.u_max {
                u *= sc.u_max / n;
            }
        }
        let d = match sc.disturbance {
            Disturbance::UniformDisc => in_disc(&mut self.rng, sc.d_max),
            Disturbance::Boundary => {
                let a = self.rng.random::<f64>() * std::f64::consts::TAU;
                Vec2::new(sc.d_max * a.cos(), sc.d_max * a.sin())
            }
            Disturbance::None => Vec2::zeros(),
            Disturbance::Adversarial => {
                let centres: Vec<Vec2> = self.targets.iter().map(|s| s.position).collect();
                let t = i64::from(self.t);
                crate::adversary::disturbance(&self.shield, self.x, u, &centres, t, sc.d_max)
            }
        };
        if let Some(r) = &mut self.record {
            r.push(StepRecord {
                t: self.t,
                agent: self.x,
                u_rl,
                action: u,
                report: report.clone(),
                centres: self.targets.iter().map(|s| s.position).collect(),
            });
        }
        self.x += u + d;
        let next = self.t as usize + 1;
        // Regions that fight back move first, in table order, each after the ones before it.
        if self.adversarial {
            let moved = self.adversarial_moves();
            for ((state, target), p) in self.motion.iter_mut().zip(&sc.targets).zip(moved) {
                if let crate::scenario::Motion::Adversarial { .. } = target.motion {
                    state.position = p;
                }
            }
        }
        // Each target moves, and the agent's membership in it joins its signal.
        for (((target, state), (ts, track)), column) in sc
            .targets
            .iter()
            .zip(&mut self.motion)
            .zip(self.targets.iter_mut().zip(&*self.tracks))
            .zip(&mut self.signals)
        {
            // Where it was (a region that fights back has moved already).
            let before = ts.position;
            match track.as_deref().and_then(|tr| tr.get(next)) {
                Some(&p) => state.position = p,
                None => target.motion.step(
                    state,
                    self.t,
                    (sc.world_min, sc.world_max),
                    target.region.envelope.as_ref(),
                    self.x,
                    &mut self.rng,
                ),
            }
            *ts = TargetState { position: state.position, velocity: state.position - before };
            column.push(target.region.shape.membership(state.position, self.x));
        }
        self.t += 1;
        let reward = sc.reward.at(self.x);
        self.agent_trace.push(self.x);
        let s = &mut self.stats;
        s.steps += 1;
        s.ret += reward;
        s.min_barrier = s.min_barrier.min(report.barrier);
        s.total_slack += report.slack;
        s.interventions += u64::from(report.intervened);
        s.infeasible_steps += u64::from(!report.feasible);
        for hit in &report.hits {
            s.max_lateness = s.max_lateness.max(hit.lateness);
        }
        self.executed = u;
        self.barrier = report.barrier;
        self.stepped = true;
        Ok((reward, self.t >= sc.horizon))
    }

    /// Judges the episode so far with the STL monitor on the real trajectory and target tracks
    /// (the shield's bookkeeping plays no part), and returns its statistics.
    pub fn finish(&mut self) -> Result<EpisodeStats, EnvError> {
        let cols: Vec<&[f64]> = self.signals.iter().map(Vec::as_slice).collect();
        let mut stats = self.stats.clone();
        (stats.robustness, stats.satisfied) = self.monitor.judge_at(&cols, 0, stl::Mode::Strict)?;
        // Visits the plan still owes past their deadline count as late by the time elapsed.
        let now = i64::from(self.t);
        for e in self.shield.plan() {
            if e.deadline < now {
                stats.max_lateness = stats.max_lateness.max(now - e.deadline);
            }
        }
        Ok(stats)
    }

    /// Where the regions that fight back move this step ([`crate::adversary`]), the agent
    /// having moved: every region's centre after the move (the others where they are).
    #[cold]
    fn adversarial_moves(&self) -> Vec<Vec2> {
        let sc = &*self.scenario;
        let mut centres: Vec<Vec2> = self.targets.iter().map(|s| s.position).collect();
        let bait = crate::adversary::baiting(self.feint, self.t);
        for (k, target) in sc.targets.iter().enumerate() {
            if let crate::scenario::Motion::Adversarial { .. } = target.motion {
                let bounds = (sc.world_min, sc.world_max);
                let (x, t) = (self.x, i64::from(self.t));
                crate::adversary::region_move(&self.shield, k, x, &mut centres, t, bounds, bait);
            }
        }
        centres
    }

    /// The records of the current episode, if recording.
    pub fn records(&self) -> Option<&[StepRecord]> {
        self.record.as_deref()
    }

    /// Agent positions of the episode so far (one per sample).
    pub fn agent_trace(&self) -> &[Vec2] {
        &self.agent_trace
    }

    /// Each target's membership signal of the agent over the episode so far (positive
    /// inside): what the STL monitor judges.
    pub fn signals(&self) -> &[Vec<f64>] {
        &self.signals
    }
}
