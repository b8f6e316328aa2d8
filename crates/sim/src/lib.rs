#![doc = include_str!("../README.md")]
#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod batch;
pub mod env;
pub mod mcap_log;
pub mod metrics;
pub mod policy;
pub mod rollout;
pub mod scenario;
pub mod trace_csv;

pub use env::{Env, EnvError};
pub use metrics::{EpisodeStats, Summary};
pub use policy::Policy;
pub use rollout::{Rollout, RolloutConfig, RolloutError};
pub use scenario::{Scenario, ScenarioError};
