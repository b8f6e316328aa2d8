//! The CLI's built-in learners.

use rand_pcg::Pcg64Mcg;
use shield::Vec2;

use crate::env::in_disc;
use crate::scenario::Scenario;

/// A built-in policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Policy {
    /// Always `u = 0`.
    Zero,
    /// Uniform in the input disc `|u| <= u_max`.
    Random,
    /// Straight at the reward's goal at full speed: the greedy learner that ignores the task.
    Goal,
}

impl Policy {
    /// The action at `x`; a random policy draws from `rng` (the episode's stream).
    #[inline]
    pub fn act(self, scenario: &Scenario, x: Vec2, rng: &mut Pcg64Mcg) -> Vec2 {
        match self {
            Policy::Zero => Vec2::zeros(),
            Policy::Random => in_disc(rng, scenario.u_max),
            Policy::Goal => {
                let d = scenario.reward.centre - x;
                let n = d.norm();
                if n > 0.0 { d * (scenario.u_max.min(n) / n) } else { Vec2::zeros() }
            }
        }
    }

    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Policy::Zero => "zero",
            Policy::Random => "random",
            Policy::Goal => "goal",
        }
    }
}
