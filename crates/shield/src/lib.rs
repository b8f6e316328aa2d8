#![doc = include_str!("../README.md")]
#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

mod cbf_qp;
mod envelope;
mod error;
pub mod exact;
mod frame;
pub mod geometry;
pub mod guarantee;
mod lean;
pub mod plan;
pub mod qp;
pub mod route;
pub mod search;
mod shield;
mod task;

pub use envelope::Envelope;
pub use error::{Error, Parameter, Result};
pub use frame::{default_margin, margin_floor, margin_floor_in, ulp};
pub use geometry::{Shape, Short, Vec2, robust_norm};
pub use guarantee::{Guarantee, Limitation};
pub use plan::{Engagement, Event};
pub use shield::{
    Config, EventInfo, Hit, Mode, QpSolver, Report, Shield, StartProblem, TargetState,
};
pub use smallvec;
pub use stl;
pub use task::{Region, Task, TaskKind, compile};
