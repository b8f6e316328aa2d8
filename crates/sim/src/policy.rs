//! The CLI's built-in learners, and what a rollout runs: one of them or a trained actor.

use std::path::Path;
use std::sync::Arc;

use shield::{Engagement, TaskKind, Vec2, search::Progress};

use crate::actor::{Actor, ActorError, PolicyFileError};
use crate::env::{Env, in_disc};

/// A built-in policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Policy {
    /// Always `u = 0`.
    Zero,
    /// Uniform in the input disc `|u| <= u_max`.
    Random,
    /// Straight at the reward's goal at full speed: the greedy learner that ignores the task.
    Goal,
    /// Pushes at full speed toward the violation nearest to happening: into the nearest region
    /// to avoid, out of a region to keep or hold, away from the next region to visit (one step
    /// in five a random action instead, so that it does not settle where the shield stops it).
    Adversarial,
}

impl Policy {
    /// Every policy, in the order of their names.
    pub const ALL: [Policy; 4] = [Policy::Zero, Policy::Random, Policy::Goal, Policy::Adversarial];

    /// The action for the environment's current state; the random ones draw from its RNG (the
    /// episode's stream), so a rollout is reproducible.
    #[inline]
    pub fn act(self, env: &mut Env) -> Vec2 {
        let u_max = env.scenario().u_max;
        match self {
            Policy::Zero => Vec2::zeros(),
            Policy::Random => in_disc(env.rng(), u_max),
            Policy::Goal => toward(env.scenario().reward.centre - env.agent(), u_max),
            Policy::Adversarial => {
                if rand::RngExt::random::<f64>(env.rng()) < 0.2 {
                    in_disc(env.rng(), u_max)
                } else {
                    adversarial(env) * u_max
                }
            }
        }
    }

    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Policy::Zero => "zero",
            Policy::Random => "random",
            Policy::Goal => "goal",
            Policy::Adversarial => "adversarial",
        }
    }
}

impl std::fmt::Display for Policy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Policy {
    type Err = String;

    fn from_str(s: &str) -> Result<Policy, String> {
        Policy::ALL.into_iter().find(|p| p.name() == s).ok_or_else(|| {
            let names: Vec<&str> = Policy::ALL.iter().map(|p| p.name()).collect();
            format!("policy '{s}': expected one of {}", names.join(", "))
        })
    }
}

/// What chooses the actions of a rollout: a built-in policy, or a trained actor read from a
/// policy file ([`Actor`]).
#[derive(Debug, Clone)]
pub enum Controller {
    /// A built-in policy.
    Builtin(Policy),
    /// A trained actor; a rollout steps the environments of a worker together and asks it for
    /// all their actions at once.
    Actor(Arc<Actor>),
}

impl Controller {
    /// Its name in a rollout summary: the policy's, or the actor file's.
    pub fn name(&self) -> &str {
        match self {
            Controller::Builtin(p) => p.name(),
            Controller::Actor(a) => a.name(),
        }
    }
}

impl Controller {
    /// A built-in policy by name, or else the actor in the policy file at that path.
    pub fn open(spec: &str) -> Result<Controller, PolicyFileError> {
        if let Ok(p) = spec.parse::<Policy>() {
            return Ok(Controller::Builtin(p));
        }
        let path = Path::new(spec);
        if !path.exists() {
            let names: Vec<&str> = Policy::ALL.iter().map(|p| p.name()).collect();
            return Err(PolicyFileError {
                path: path.to_owned(),
                error: ActorError::Io(format!(
                    "no such file, and not a built-in policy ({})",
                    names.join(", ")
                )),
            });
        }
        Actor::load(path).map(|a| Controller::Actor(Arc::new(a)))
    }
}

impl From<Policy> for Controller {
    fn from(p: Policy) -> Controller {
        Controller::Builtin(p)
    }
}

/// `d` shortened to at most `len`.
fn toward(d: Vec2, len: f64) -> Vec2 {
    let n = d.norm();
    if n > 0.0 { d * (len.min(n) / n) } else { Vec2::zeros() }
}

/// The unit direction toward the nearest violation (zero when nothing can be violated): each
/// candidate's distance to happening in metres, the smallest wins.
fn adversarial(env: &Env) -> Vec2 {
    let sh = env.shield();
    let sc = env.scenario();
    let x = env.agent();
    let t = i64::from(env.t());
    let centre = |r: usize| env.targets()[r].position;
    let shape = |r: usize| sc.targets[r].region.shape;
    let unit = |d: Vec2| if d.norm() > 0.0 { d / d.norm() } else { Vec2::new(1.0, 0.0) };
    let mut best: Option<(f64, Vec2)> = None;
    let mut offer = |gap: f64, dir: Vec2| {
        if best.is_none_or(|(g, _)| gap < g) {
            best = Some((gap, dir));
        }
    };
    for (task, progress) in sh.tasks().iter().zip(sh.progress()) {
        match task.kind {
            TaskKind::Invariant { region, inside: false, from, to } if (from..=to).contains(&t) => {
                offer(shape(region).signed_distance(centre(region), x), unit(centre(region) - x));
            }
            TaskKind::Until { keep, .. } if *progress == (Progress::Visit { done: false }) => {
                let s = shape(keep);
                offer(
                    -s.signed_distance(centre(keep), x),
                    s.signed_distance_gradient(centre(keep), x),
                );
            }
            _ => {}
        }
    }
    if let Some(first) = sh.plan().first() {
        let r = first.region();
        let s = shape(r);
        match sh.engagement() {
            Engagement::Approach => {
                let closing = sc.u_max - sc.d_max;
                offer(sh.barrier(x) * closing, unit(x - centre(r)));
            }
            Engagement::Waiting | Engagement::Holding { .. } => {
                offer(-s.signed_distance(centre(r), x), s.signed_distance_gradient(centre(r), x));
            }
        }
    }
    best.map_or(Vec2::zeros(), |(_, d)| d)
}
