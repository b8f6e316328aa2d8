//! Episode statistics and the rollout summary (the keys of `shieldsim rollout --json`).

use serde::Serialize;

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
    /// `infeasible_steps`, `start_draws`.
    pub fn fields(&self) -> [(&'static str, Stat); 11] {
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
        ]
    }

    /// The names of [`fields`](Self::fields).
    pub fn keys() -> [&'static str; 11] {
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
        }
    }
}

/// A rollout's summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Episodes run.
    pub episodes: u64,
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
    /// Least barrier value seen.
    pub min_barrier: f64,
    /// Mean CBF-QP slack per step.
    pub mean_slack: f64,
    /// Fraction of steps where the shield changed the action.
    pub intervention_rate: f64,
    /// Steps where the shield could not meet its constraints.
    pub infeasible_steps: u64,
    /// Mean draws for a feasible start.
    pub mean_start_draws: f64,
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

impl Summary {
    /// Aggregates episode statistics (in episode order, so the result is deterministic).
    pub fn from_episodes(stats: &[EpisodeStats]) -> Summary {
        let n = stats.len() as f64;
        let steps: u64 = stats.iter().map(|s| s.steps).sum();
        let sat = stats.iter().filter(|s| s.satisfied).count() as u64;
        let mean = |f: fn(&EpisodeStats) -> f64| {
            if stats.is_empty() { 0.0 } else { stats.iter().map(f).sum::<f64>() / n }
        };
        let per_step = |x: f64| if steps == 0 { 0.0 } else { x / steps as f64 };
        Summary {
            episodes: stats.len() as u64,
            steps,
            satisfaction_rate: if stats.is_empty() { 0.0 } else { sat as f64 / n },
            violations: stats.len() as u64 - sat,
            mean_return: mean(|s| s.ret),
            mean_robustness: mean(|s| s.robustness),
            max_lateness_steps: stats.iter().map(|s| s.max_lateness).max().unwrap_or(0),
            min_barrier: stats.iter().map(|s| s.min_barrier).fold(f64::INFINITY, f64::min),
            mean_slack: per_step(stats.iter().map(|s| s.total_slack).sum()),
            intervention_rate: per_step(stats.iter().map(|s| s.interventions as f64).sum()),
            infeasible_steps: stats.iter().map(|s| s.infeasible_steps).sum(),
            mean_start_draws: mean(|s| s.start_draws as f64),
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
        }
    }
}
