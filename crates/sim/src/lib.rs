#![doc = include_str!("../README.md")]
#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod actor;
mod adversary;
pub mod batch;
pub mod env;
pub mod exact_sum;
pub mod generate;
pub mod mcap_log;
pub mod metrics;
pub mod policy;
pub mod rollout;
pub mod scenario;
pub mod trace_csv;

pub use env::{Env, EnvError};

/// The most worker threads a rollout or a batch may ask for: far more than any machine this
/// runs on has cores, and few enough that starting them cannot bring a machine down.
pub const MAX_THREADS: usize = 256;
/// The most episodes one rollout may run: it keeps every episode's statistics (about a
/// hundred bytes each). Split a larger study into rollouts with different seeds.
pub const MAX_EPISODES: u64 = 100_000_000;
/// The most environments one batch may hold.
pub const MAX_ENVS: usize = 1 << 20;

/// A count out of range: episodes, environments or threads.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what} = {value} must be in [1, {max}]")]
pub struct CountError {
    /// What was counted.
    pub what: &'static str,
    /// The count asked for.
    pub value: u64,
    /// The largest allowed.
    pub max: u64,
}

/// `Ok` when `value` is in `1..=max`, else which count is out of range.
pub(crate) fn check_count(what: &'static str, value: u64, max: u64) -> Result<(), CountError> {
    if (1..=max).contains(&value) { Ok(()) } else { Err(CountError { what, value, max }) }
}
pub use actor::{Actor, ActorError, PolicyFileError};
pub use metrics::{EpisodeStats, MergeError, Summary};
pub use policy::{Controller, Policy};
pub use rollout::{Rollout, RolloutConfig, RolloutError};
pub use scenario::{Scenario, ScenarioError};
