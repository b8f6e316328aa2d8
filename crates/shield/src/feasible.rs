//! Feasible initial states (paper Def. 2): draw start states until a feasible plan exists.

use rand::{Rng, RngExt};

use crate::error::{Error, Result};
use crate::geometry::Vec2;
use crate::shield::Shield;

/// Where to draw start states from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StartRegion {
    /// Uniform in the axis-aligned rectangle `[min, max]`.
    Rect {
        /// Lower corner.
        min: Vec2,
        /// Upper corner.
        max: Vec2,
    },
    /// Uniform in the disc of the given radius around the centre.
    Disc {
        /// Centre.
        centre: Vec2,
        /// Radius.
        radius: f64,
    },
}

impl StartRegion {
    /// One uniform draw.
    pub fn sample(&self, rng: &mut impl Rng) -> Vec2 {
        match *self {
            StartRegion::Rect { min, max } => {
                Vec2::new(rng.random_range(min.x..=max.x), rng.random_range(min.y..=max.y))
            }
            StartRegion::Disc { centre, radius } => {
                let r = radius * rng.random::<f64>().sqrt();
                let a = rng.random_range(0.0..std::f64::consts::TAU);
                centre + Vec2::new(r * a.cos(), r * a.sin())
            }
        }
    }
}

/// A feasible start and how many draws it took.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Start {
    /// The start state.
    pub position: Vec2,
    /// Its barrier (non-negative).
    pub barrier: f64,
    /// Draws made, this one included.
    pub draws: usize,
}

/// Draws start states from `region` until the shield finds a feasible plan (barrier >= 0) with
/// the region centres at `targets` at time `t`; fails after `max_draws`. The shield is left
/// reset at the start found.
pub fn sample_start(
    shield: &mut Shield,
    targets: &[Vec2],
    t: i64,
    region: StartRegion,
    max_draws: usize,
    rng: &mut impl Rng,
) -> Result<Start> {
    for draw in 1..=max_draws {
        let x = region.sample(rng);
        let b = shield.reset(x, targets, t)?;
        if b >= 0.0 {
            return Ok(Start { position: x, barrier: b, draws: draw });
        }
    }
    Err(Error::InfeasibleStart {
        draws: max_draws,
        hint: "no draw had a feasible plan: start closer to the first targets, loosen the \
               deadlines or raise u_max"
            .into(),
    })
}
