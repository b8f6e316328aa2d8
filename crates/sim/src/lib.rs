//! Scenarios, batched rollouts with the STL shield in the loop, and the pieces of the
//! `shieldsim` command line.
//!
//! For now this crate holds the trace reader behind `shieldsim robustness`; the simulator
//! itself comes with the simulator issue.

pub mod trace_csv;
