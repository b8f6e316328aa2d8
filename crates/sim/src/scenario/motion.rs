//! Target motion: how the regions really move (the shield only knows their speed bounds).

use rand::{Rng, RngExt};
use shield::Vec2;

use super::file::MotionFile;

/// A motion model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    /// Fixed.
    Static(Vec2),
    /// Back and forth on a segment.
    Shuttle {
        /// Start.
        from: Vec2,
        /// Other end.
        to: Vec2,
        /// Speed.
        speed: f64,
        /// `|to - from|`, kept so a step needs no square root.
        length: f64,
    },
    /// Around a circle.
    Circle {
        /// Centre.
        centre: Vec2,
        /// Radius.
        radius: f64,
        /// Speed along the circle.
        speed: f64,
        /// Angle at t = 0.
        phase: f64,
    },
    /// Random heading, constant speed, reflecting at the world's bounds.
    RandomWalk {
        /// Start.
        start: Vec2,
        /// Speed.
        speed: f64,
        /// Largest turn per step.
        turn: f64,
    },
    /// Straight away from the agent at full speed, held inside the world's bounds: the worst
    /// case of a region to visit.
    Flee {
        /// Start.
        start: Vec2,
        /// Speed.
        speed: f64,
    },
    /// Straight at the agent at full speed (stopping on it), held inside the world's bounds:
    /// the worst case of a region to avoid.
    Pursue {
        /// Start.
        start: Vec2,
        /// Speed.
        speed: f64,
    },
    /// Each step the worst of several moves for the shield, chosen after it has acted
    /// (`sim::adversary`); the environment moves it, held inside the world's bounds.
    Adversarial {
        /// Start.
        start: Vec2,
        /// Speed.
        speed: f64,
    },
}

impl std::fmt::Display for Motion {
    /// In words, as `shieldsim check --scenario` prints it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let at = |p: Vec2| format!("({}, {})", p.x, p.y);
        match *self {
            Motion::Static(p) => write!(f, "static at {}", at(p)),
            Motion::Shuttle { from, to, speed, .. } => {
                write!(f, "shuttle {} <-> {} at {speed} m/step", at(from), at(to))
            }
            Motion::Circle { centre, radius, speed, phase } => write!(
                f,
                "circle around {} of radius {radius} at {speed} m/step from angle {phase}",
                at(centre)
            ),
            Motion::RandomWalk { start, speed, turn } => write!(
                f,
                "random walk from {} at {speed} m/step turning up to {turn} rad/step",
                at(start)
            ),
            Motion::Flee { start, speed } => {
                write!(f, "flees the agent from {} at {speed} m/step", at(start))
            }
            Motion::Pursue { start, speed } => {
                write!(f, "pursues the agent from {} at {speed} m/step", at(start))
            }
            Motion::Adversarial { start, speed } => {
                write!(f, "moves against the shield from {} at {speed} m/step", at(start))
            }
        }
    }
}

/// The per-episode state of a motion (only random walks have any).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionState {
    /// Current position.
    pub position: Vec2,
    /// Heading (radians), for random walks.
    pub heading: f64,
}

impl Motion {
    pub(crate) fn from_file(m: &MotionFile) -> Result<Motion, String> {
        let p = |a: super::file::Point| Vec2::new(a.0[0], a.0[1]);
        let ok = |x: f64| x.is_finite() && x >= 0.0;
        let m = match *m {
            MotionFile::Static { position } => Motion::Static(p(position)),
            MotionFile::Shuttle { from, to, speed } => {
                if !ok(speed) || p(from) == p(to) {
                    return Err(
                        "shuttle: the ends must differ and the speed be non-negative".into()
                    );
                }
                Motion::Shuttle {
                    from: p(from),
                    to: p(to),
                    speed,
                    length: (p(to) - p(from)).norm(),
                }
            }
            MotionFile::Circle { centre, radius, speed, phase } => {
                if !(radius.is_finite() && radius > 0.0) {
                    return Err(format!("circle: radius = {radius} must be a positive length"));
                }
                if !ok(speed) {
                    return Err(format!("circle: speed = {speed} must be a non-negative speed"));
                }
                if !phase.is_finite() {
                    return Err(format!("circle: phase = {phase} must be a finite angle"));
                }
                Motion::Circle { centre: p(centre), radius, speed, phase }
            }
            MotionFile::RandomWalk { start, speed, turn } => {
                if !(ok(speed) && ok(turn)) {
                    return Err("random_walk: speed and turn must be non-negative".into());
                }
                Motion::RandomWalk { start: p(start), speed, turn }
            }
            MotionFile::Flee { start, speed }
            | MotionFile::Pursue { start, speed }
            | MotionFile::Adversarial { start, speed } => {
                if !ok(speed) {
                    return Err(format!("speed = {speed} must be a non-negative speed"));
                }
                match *m {
                    MotionFile::Flee { .. } => Motion::Flee { start: p(start), speed },
                    MotionFile::Pursue { .. } => Motion::Pursue { start: p(start), speed },
                    _ => Motion::Adversarial { start: p(start), speed },
                }
            }
        };
        let finite = |v: Vec2| v.x.is_finite() && v.y.is_finite();
        if !finite(m.position(0)) {
            return Err("positions must be finite".into());
        }
        Ok(m)
    }

    /// Points whose bounding box holds every position the motion can reach (the start of a
    /// random walk, which reflects at the world's bounds).
    pub fn extremes(&self) -> Vec<Vec2> {
        match *self {
            Motion::Static(p) => vec![p],
            Motion::Shuttle { from, to, .. } => vec![from, to],
            Motion::Circle { centre, radius, .. } => {
                [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)]
                    .into_iter()
                    .map(|(a, b)| centre + Vec2::new(a * radius, b * radius))
                    .collect()
            }
            Motion::RandomWalk { start, .. }
            | Motion::Flee { start, .. }
            | Motion::Pursue { start, .. }
            | Motion::Adversarial { start, .. } => vec![start],
        }
    }

    /// Whether its positions depend on the episode (its random draws or the agent's moves):
    /// the others are the same in every episode.
    pub fn is_reactive(&self) -> bool {
        matches!(
            self,
            Motion::RandomWalk { .. }
                | Motion::Flee { .. }
                | Motion::Pursue { .. }
                | Motion::Adversarial { .. }
        )
    }

    /// The largest distance it covers in one step.
    pub fn speed(&self) -> f64 {
        match *self {
            Motion::Static(_) => 0.0,
            Motion::Shuttle { speed, .. }
            | Motion::Circle { speed, .. }
            | Motion::RandomWalk { speed, .. }
            | Motion::Flee { speed, .. }
            | Motion::Pursue { speed, .. }
            | Motion::Adversarial { speed, .. } => speed,
        }
    }

    /// Position at step `t` for the deterministic models (the start for the others).
    pub fn position(&self, t: u32) -> Vec2 {
        let t = f64::from(t);
        match *self {
            Motion::Static(p) => p,
            Motion::Shuttle { from, to, speed, length: len } => {
                let d = to - from;
                let period = 2.0 * len;
                let x = speed * t;
                let s = x - period * (x / period).floor();
                from + d * ((if s <= len { s } else { 2.0 * len - s }) / len)
            }
            Motion::Circle { centre, radius, speed, phase } => {
                let a = phase + speed * t / radius;
                centre + Vec2::new(radius * a.cos(), radius * a.sin())
            }
            Motion::RandomWalk { start, .. }
            | Motion::Flee { start, .. }
            | Motion::Pursue { start, .. }
            | Motion::Adversarial { start, .. } => start,
        }
    }

    /// The state at the start of an episode (a random walk draws its first heading).
    pub fn start(&self, rng: &mut impl Rng) -> MotionState {
        let heading = match self {
            Motion::RandomWalk { .. } => rng.random_range(0.0..std::f64::consts::TAU),
            _ => 0.0,
        };
        MotionState { position: self.position(0), heading }
    }

    /// Where it would leave `envelope` by more than `tol`, if it could: the point, or for a
    /// motion that reacts to the agent its start (it is then held inside, as at the world's
    /// bounds).
    pub fn leaves(&self, envelope: &shield::Envelope, tol: f64) -> Option<String> {
        let at = |p: Vec2| format!("reaches ({}, {})", p.x, p.y);
        match *self {
            Motion::Circle { centre, radius, .. } => (!envelope
                .contains_circle(centre, radius, tol))
            .then(|| format!("circles around ({}, {}) at radius {radius}", centre.x, centre.y)),
            Motion::Static(p) | Motion::Shuttle { from: p, .. } if !envelope.contains(p, tol) => {
                Some(at(p))
            }
            Motion::Shuttle { to, .. } if !envelope.contains(to, tol) => Some(at(to)),
            Motion::RandomWalk { start, .. }
            | Motion::Flee { start, .. }
            | Motion::Pursue { start, .. }
            | Motion::Adversarial { start, .. }
                if !envelope.contains(start, tol) =>
            {
                Some(format!("starts at ({}, {})", start.x, start.y))
            }
            _ => None,
        }
    }

    /// Advances `state` from step `t` to `t + 1` inside the world `[min, max]` and the
    /// `envelope` if any (a motion that reacts is held to both: the nearest point of the
    /// envelope is no farther from where it was than where it aimed, so its speed holds), the
    /// agent being at `agent` (after its own move).
    pub fn step(
        &self,
        state: &mut MotionState,
        t: u32,
        (min, max): (Vec2, Vec2),
        envelope: Option<&shield::Envelope>,
        agent: Vec2,
        rng: &mut impl Rng,
    ) {
        match *self {
            Motion::Flee { speed, .. } | Motion::Pursue { speed, .. } => {
                let away = state.position - agent;
                let n = away.norm();
                let step = match self {
                    // From on top of the agent, flee along +x.
                    Motion::Flee { .. } if n > 0.0 => away * (speed / n),
                    Motion::Flee { .. } => Vec2::new(speed, 0.0),
                    _ if n > 0.0 => -away * (speed.min(n) / n),
                    _ => Vec2::zeros(),
                };
                let p = state.position + step;
                // Held inside the world: the clamp only shortens the move.
                let p = Vec2::new(p.x.clamp(min.x, max.x), p.y.clamp(min.y, max.y));
                state.position = envelope.map_or(p, |e| e.nearest(p));
            }
            Motion::RandomWalk { speed, turn, .. } => {
                if turn > 0.0 {
                    state.heading += rng.random_range(-turn..=turn);
                }
                let mut p = state.position
                    + Vec2::new(speed * state.heading.cos(), speed * state.heading.sin());
                let (mut dx, mut dy) = (state.heading.cos(), state.heading.sin());
                for axis in 0..2 {
                    let (lo, hi) = (min[axis], max[axis]);
                    if p[axis] < lo {
                        p[axis] = (2.0 * lo - p[axis]).min(hi);
                    } else if p[axis] > hi {
                        p[axis] = (2.0 * hi - p[axis]).max(lo);
                    } else {
                        continue;
                    }
                    if axis == 0 { dx = -dx } else { dy = -dy }
                }
                state.heading = dy.atan2(dx);
                state.position = p;
                // At the envelope's edge, turned back into it.
                if let Some(e) = envelope {
                    let q = e.nearest(p);
                    if q != p {
                        state.heading += std::f64::consts::PI;
                        state.position = q;
                    }
                }
            }
            // Moved by the environment, which knows the shield (`crate::adversary`).
            Motion::Adversarial { .. } => {}
            _ => state.position = self.position(t + 1),
        }
    }
}
