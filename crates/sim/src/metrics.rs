//! Episode statistics and the rollout summary (the keys of `shieldsim rollout --json`).

use serde::{Deserialize, Serialize};

use crate::exact_sum::ExactSum;

/// What one episode did. Its statistics by name ([`fields`](Self::fields)) are the one list
/// that serde and the Python binding's dicts both read.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeStats {
    /// The STL monitor's verdict at t = 0 on the real trajectory.
    pub satisfied: bool,
    /// Robustness at t = 0.
    pub robustness: f64,
    /// Sum of rewards.
    pub ret: f64,
    /// Steps taken.
    pub steps: u64,
    /// The largest lateness of any visit, in steps (the time relaxation).
    pub max_lateness: i64,
    /// The least barrier value seen.
    pub min_barrier: f64,
    /// Sum of the CBF-QP slack.
    pub total_slack: f64,
    /// Steps where the shield changed the action.
    pub interventions: u64,
    /// Steps where the shield could not meet its constraints.
    pub infeasible_steps: u64,
    /// Draws needed for a feasible start.
    pub start_draws: usize,
    /// Whether the start was proven: the exact shield, every condition of its proof met, and
    /// a start it can enforce the task from in the worst case (under best effort, a start
    /// that is not is run too).
    pub proven_start: bool,
}

/// The value of one episode statistic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stat {
    /// A verdict.
    Bool(bool),
    /// A real number.
    Real(f64),
    /// A signed count (steps late).
    Int(i64),
    /// A count.
    Count(u64),
}

impl Serialize for Stat {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match *self {
            Stat::Bool(b) => serializer.serialize_bool(b),
            Stat::Real(x) => serializer.serialize_f64(x),
            Stat::Int(n) => serializer.serialize_i64(n),
            Stat::Count(n) => serializer.serialize_u64(n),
        }
    }
}

impl EpisodeStats {
    /// The statistics by name, in order: `satisfied`, `robustness`, `return`, `length` (steps),
    /// `max_lateness`, `min_barrier`, `total_slack`, `interventions`, `intervention_rate`,
    /// `infeasible_steps`, `start_draws`, `proven_start`.
    pub fn fields(&self) -> [(&'static str, Stat); 12] {
        [
            ("satisfied", Stat::Bool(self.satisfied)),
            ("robustness", Stat::Real(self.robustness)),
            ("return", Stat::Real(self.ret)),
            ("length", Stat::Count(self.steps)),
            ("max_lateness", Stat::Int(self.max_lateness)),
            ("min_barrier", Stat::Real(self.min_barrier)),
            ("total_slack", Stat::Real(self.total_slack)),
            ("interventions", Stat::Count(self.interventions)),
            ("intervention_rate", Stat::Real(self.intervention_rate())),
            ("infeasible_steps", Stat::Count(self.infeasible_steps)),
            ("start_draws", Stat::Count(self.start_draws as u64)),
            ("proven_start", Stat::Bool(self.proven_start)),
        ]
    }

    /// The names of [`fields`](Self::fields).
    pub fn keys() -> [&'static str; 12] {
        EpisodeStats::default().fields().map(|(k, _)| k)
    }

    /// The fraction of steps where the shield changed the action (0 for an empty episode).
    pub fn intervention_rate(&self) -> f64 {
        if self.steps > 0 { self.interventions as f64 / self.steps as f64 } else { 0.0 }
    }
}

impl Serialize for EpisodeStats {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let fields = self.fields();
        let mut map = serializer.serialize_map(Some(fields.len()))?;
        for (key, value) in fields {
            map.serialize_entry(key, &value)?;
        }
        map.end()
    }
}

impl Default for EpisodeStats {
    fn default() -> Self {
        EpisodeStats {
            satisfied: false,
            robustness: f64::NAN,
            ret: 0.0,
            steps: 0,
            max_lateness: 0,
            min_barrier: f64::INFINITY,
            total_slack: 0.0,
            interventions: 0,
            infeasible_steps: 0,
            start_draws: 0,
            proven_start: false,
        }
    }
}

/// Exact sums of a rollout's episodes, as canonical expansions ([`ExactSum::canonical`]):
/// what shards of one rollout add up to the same bits as the rollout in one piece.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Sums {
    /// Of the episode returns.
    #[serde(rename = "return")]
    pub ret: Vec<f64>,
    /// Of the robustness values at t = 0.
    pub robustness: Vec<f64>,
    /// Of the CBF-QP slack, over every step.
    pub slack: Vec<f64>,
}

/// A rollout's summary. Its counts, sums, minima and maxima combine exactly:
/// [`Summary::merge`] of the summaries of consecutive ranges of episodes is the summary of the
/// whole range, every key but the timing equal to the bit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Episodes run.
    pub episodes: u64,
    /// The index of the first (the rollout ran episodes `first_episode..first_episode +
    /// episodes`, episode `k` on the stream `(seed, k, 0)`).
    #[serde(default)]
    pub first_episode: u64,
    /// Steps run (all episodes).
    pub steps: u64,
    /// Fraction of episodes the monitor judged satisfied, in [0, 1].
    pub satisfaction_rate: f64,
    /// Episodes judged violated.
    pub violations: u64,
    /// Mean episode return.
    pub mean_return: f64,
    /// Mean robustness at t = 0.
    pub mean_robustness: f64,
    /// Largest lateness of any visit (steps).
    pub max_lateness_steps: i64,
    /// Least barrier value seen (`null` in JSON when no step ran).
    #[serde(deserialize_with = "number_or_null")]
    pub min_barrier: f64,
    /// Mean CBF-QP slack per step.
    pub mean_slack: f64,
    /// Fraction of steps where the shield changed the action.
    pub intervention_rate: f64,
    /// Steps where the shield changed the action.
    #[serde(default)]
    pub interventions: u64,
    /// Steps where the shield could not meet its constraints.
    pub infeasible_steps: u64,
    /// Mean draws for a feasible start.
    pub mean_start_draws: f64,
    /// Draws for a feasible start, all episodes.
    #[serde(default)]
    pub start_draws: u64,
    /// Episodes whose start was proven ([`EpisodeStats::proven_start`]).
    #[serde(default)]
    pub proven_episodes: u64,
    /// The exact sums the means come from.
    #[serde(default)]
    pub sums: Sums,
    /// Environment steps per second of wall time.
    pub steps_per_second: f64,
    /// Wall time (s).
    pub wall_seconds: f64,
    /// Worker threads.
    pub threads: usize,
    /// Seed.
    pub seed: u64,
    /// Scenario name.
    pub scenario: String,
    /// Shield mode.
    pub shield: String,
    /// Policy.
    pub policy: String,
    /// The standard deviation of the exploration noise on the policy's actions (0: none).
    pub policy_noise: f64,
    /// What the run's shield proves: `"proven"` or `"best-effort"` for `exact`, `"none"` for
    /// the other modes (docs/exact-shield.md).
    pub guarantee: String,
    /// With `"best-effort"`, the conditions of the exact shield's proof the scenario breaks.
    pub limitations: Vec<String>,
    /// Whether the run was interrupted before all episodes finished.
    pub interrupted: bool,
}

/// JSON writes an infinite `f64` as `null`: read it back as +infinity.
fn number_or_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
}

/// Why summaries cannot be merged.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MergeError {
    /// Nothing to merge.
    #[error("no summaries to merge")]
    Empty,
    /// Summaries of different rollouts.
    #[error("the summaries are of different rollouts: '{key}' is {a} in one and {b} in another")]
    Mismatch {
        /// The key that differs.
        key: &'static str,
        /// One value.
        a: String,
        /// Another.
        b: String,
    },
    /// The episode ranges do not follow each other.
    #[error(
        "the episodes do not follow each other: one summary ends before episode {end}, the next \
         starts at {next}"
    )]
    Gap {
        /// Where one range ends (exclusive).
        end: u64,
        /// Where the next one starts.
        next: u64,
    },
}

impl Summary {
    /// Aggregates episode statistics (in episode order, so the result is deterministic), the
    /// first being episode `first_episode`.
    pub fn from_episodes(stats: &[EpisodeStats], first_episode: u64) -> Summary {
        let sum = |f: fn(&EpisodeStats) -> f64| {
            let mut s = ExactSum::new();
            for e in stats {
                s.add(f(e));
            }
            s.canonical()
        };
        let sums = Sums {
            ret: sum(|s| s.ret),
            robustness: sum(|s| s.robustness),
            slack: sum(|s| s.total_slack),
        };
        let mut summary = Summary {
            episodes: stats.len() as u64,
            first_episode,
            steps: stats.iter().map(|s| s.steps).sum(),
            satisfaction_rate: 0.0,
            violations: stats.iter().filter(|s| !s.satisfied).count() as u64,
            mean_return: 0.0,
            mean_robustness: 0.0,
            max_lateness_steps: stats.iter().map(|s| s.max_lateness).max().unwrap_or(0),
            min_barrier: stats.iter().map(|s| s.min_barrier).fold(f64::INFINITY, f64::min),
            mean_slack: 0.0,
            intervention_rate: 0.0,
            interventions: stats.iter().map(|s| s.interventions).sum(),
            infeasible_steps: stats.iter().map(|s| s.infeasible_steps).sum(),
            mean_start_draws: 0.0,
            start_draws: stats.iter().map(|s| s.start_draws as u64).sum(),
            proven_episodes: stats.iter().filter(|s| s.proven_start).count() as u64,
            sums,
            steps_per_second: 0.0,
            wall_seconds: 0.0,
            threads: 0,
            seed: 0,
            scenario: String::new(),
            shield: String::new(),
            policy: String::new(),
            policy_noise: 0.0,
            guarantee: String::new(),
            limitations: Vec::new(),
            interrupted: false,
        };
        summary.derive_means();
        summary
    }

    /// The means and rates from the counts and the exact sums.
    fn derive_means(&mut self) {
        let per = |total: f64, count: u64| if count == 0 { 0.0 } else { total / count as f64 };
        let value = |v: &[f64]| ExactSum::of(v).value();
        self.satisfaction_rate = per((self.episodes - self.violations) as f64, self.episodes);
        self.mean_return = per(value(&self.sums.ret), self.episodes);
        self.mean_robustness = per(value(&self.sums.robustness), self.episodes);
        self.mean_slack = per(value(&self.sums.slack), self.steps);
        self.intervention_rate = per(self.interventions as f64, self.steps);
        self.mean_start_draws = per(self.start_draws as f64, self.episodes);
    }

    /// The summary of consecutive ranges of episodes of one rollout (the same scenario,
    /// shield, policy, noise and seed), in any order: counts and sums added (exactly), minima
    /// and maxima taken, the means derived again. `wall_seconds` is the largest shard's (the
    /// shards ran side by side), `threads` the total, `interrupted` if any was.
    pub fn merge(parts: &[Summary]) -> Result<Summary, MergeError> {
        let mut parts: Vec<&Summary> = parts.iter().collect();
        parts.sort_by_key(|s| s.first_episode);
        let first = *parts.first().ok_or(MergeError::Empty)?;
        let mut out = first.clone();
        let (mut ret, mut rob, mut slack) = (
            ExactSum::of(&first.sums.ret),
            ExactSum::of(&first.sums.robustness),
            ExactSum::of(&first.sums.slack),
        );
        for p in &parts[1..] {
            let same = |key: &'static str, a: String, b: String| {
                if a == b { Ok(()) } else { Err(MergeError::Mismatch { key, a, b }) }
            };
            same("scenario", out.scenario.clone(), p.scenario.clone())?;
            same("shield", out.shield.clone(), p.shield.clone())?;
            same("policy", out.policy.clone(), p.policy.clone())?;
            same("policy_noise", out.policy_noise.to_string(), p.policy_noise.to_string())?;
            same("seed", out.seed.to_string(), p.seed.to_string())?;
            same("guarantee", out.guarantee.clone(), p.guarantee.clone())?;
            let end = out.first_episode + out.episodes;
            if p.first_episode != end {
                return Err(MergeError::Gap { end, next: p.first_episode });
            }
            out.episodes += p.episodes;
            out.steps += p.steps;
            out.violations += p.violations;
            out.max_lateness_steps = out.max_lateness_steps.max(p.max_lateness_steps);
            out.min_barrier = out.min_barrier.min(p.min_barrier);
            out.interventions += p.interventions;
            out.infeasible_steps += p.infeasible_steps;
            out.start_draws += p.start_draws;
            out.proven_episodes += p.proven_episodes;
            ret.merge(&ExactSum::of(&p.sums.ret));
            rob.merge(&ExactSum::of(&p.sums.robustness));
            slack.merge(&ExactSum::of(&p.sums.slack));
            out.wall_seconds = out.wall_seconds.max(p.wall_seconds);
            out.threads += p.threads;
            out.interrupted |= p.interrupted;
        }
        out.sums =
            Sums { ret: ret.canonical(), robustness: rob.canonical(), slack: slack.canonical() };
        out.derive_means();
        out.steps_per_second =
            if out.wall_seconds > 0.0 { out.steps as f64 / out.wall_seconds } else { 0.0 };
        Ok(out)
    }
}
