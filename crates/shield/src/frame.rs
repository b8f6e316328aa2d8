//! The shield's own frame (`docs/exact-shield.md`, "Numerics: the frame and the margin").
//!
//! The shield computes with positions relative to an origin near the scene and with every
//! length divided by `unit`, the power of two nearest `u_max`. Dividing by a power of two is
//! exact, so the only rounding the frame adds is the subtraction of the origin, which is at
//! most half an ulp of the coordinate and exact for points within a factor two of it. A
//! scene a billion metres from zero, or written in micrometres, is then computed with
//! numbers of the same size as the same scene in metres at the origin, and the tolerances of
//! the computation, relative to those numbers, mean the same everywhere.
//!
//! What the frame cannot remove is the resolution of the caller's own coordinates: a world
//! around `1e9` m moves its agent on a grid of about `1e-7` m, whatever the shield does.
//! [`margin_floor`] bounds the rounding one step can suffer (the world's update, the frame's
//! subtraction, the shield's own arithmetic and the tolerance of its projection); the margin
//! of the exact shield must be at least that, and a scenario that asks for less is refused.

use crate::geometry::{Shape, Vec2};
use crate::shield::Config;
use crate::task::Region;

/// Positions relative to `origin`, lengths in units of `unit` (a power of two).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Frame {
    /// Where the frame's zero is, in the caller's coordinates.
    pub(crate) origin: Vec2,
    /// The caller's length of one unit of the frame.
    pub(crate) unit: f64,
    /// `1 / unit`, exact.
    pub(crate) inv: f64,
}

impl Frame {
    /// The frame for an agent of input bound `u_max` (positive and finite), centred at
    /// `origin`.
    pub(crate) fn new(u_max: f64, origin: Vec2) -> Frame {
        let unit = power_of_two_near(u_max);
        Frame { origin, unit, inv: 1.0 / unit }
    }

    /// A point of the caller's in the frame.
    #[inline(always)]
    pub(crate) fn point(&self, p: Vec2) -> Vec2 {
        (p - self.origin) * self.inv
    }

    /// A displacement or velocity of the caller's in the frame.
    #[inline(always)]
    pub(crate) fn vector(&self, v: Vec2) -> Vec2 {
        v * self.inv
    }

    /// A displacement of the frame in the caller's units.
    #[inline(always)]
    pub(crate) fn caller_vector(&self, v: Vec2) -> Vec2 {
        v * self.unit
    }

    /// The configuration in the frame's units: every length divided by `unit`, and the slack
    /// weight of the CBF-QP multiplied by `1 / unit^2`, so that its objective
    /// `|u|^2 + K eps` has the same minimiser.
    pub(crate) fn config(&self, c: &Config) -> Config {
        Config {
            u_max: c.u_max * self.inv,
            d_max: c.d_max * self.inv,
            margin: c.margin * self.inv,
            qp_margin: c.qp_margin * self.inv,
            k_slack: c.k_slack * self.inv * self.inv,
            origin: None,
            ..*c
        }
    }

    /// A region in the frame's units, without its envelope: the frame's origin may still move
    /// at the first reset, which places the envelopes (`Shield::reset`).
    pub(crate) fn region(&self, r: &Region) -> Region {
        Region {
            name: r.name.clone(),
            shape: r.shape.scaled(self.inv),
            v_max: r.v_max * self.inv,
            envelope: None,
        }
    }
}

/// The power of two nearest `x` (positive and finite), as a factor of the frame.
fn power_of_two_near(x: f64) -> f64 {
    let e = x.log2().round().clamp(-1000.0, 1000.0) as i32;
    2f64.powi(e)
}

/// The distance from `x` to the next larger floating-point number in magnitude: the
/// resolution of coordinates around `x`.
pub fn ulp(x: f64) -> f64 {
    let a = x.abs();
    if !a.is_finite() {
        return f64::INFINITY;
    }
    f64::from_bits(a.to_bits() + 1) - a
}

/// The least margin (in the caller's length unit) that absorbs one step's rounding for an
/// agent of input bound `u_max` whose coordinates stay below `coordinates` in magnitude,
/// among points at most `extent` apart, over `horizon` steps:
///
/// - `8 ulp(coordinates)`: the world's update of the agent and of a region (each position a
///   sum of a few terms, each rounded to half an ulp) and the frame's subtraction of its
///   origin, for both;
/// - `2e-12 (extent + unit)`: the projection's relative tolerance (`1e-12` of the sizes of
///   the step's sets, which lie within `extent` of the agent) and the arithmetic of the sets
///   and of the routes, on numbers of that size;
/// - `4 eps horizon unit`: the chain's times, up to the horizon, times the closing speed.
///
/// `docs/exact-shield.md` ("Numerics") shows where each term enters the argument.
pub fn margin_floor(u_max: f64, coordinates: f64, extent: f64, horizon: f64) -> f64 {
    let unit = power_of_two_near(u_max);
    8.0 * ulp(coordinates) + 2e-12 * (extent + unit) + 4.0 * f64::EPSILON * horizon * unit
}

/// [`margin_floor`] for points inside the box `[lo, hi]`, with coordinates as far out as an
/// agent of bounds `u_max` and `d_max` goes from it in `horizon` steps: the floor a scenario's
/// loader asks of its world, and `Shield::reset` of the positions it is given.
pub fn margin_floor_in(u_max: f64, d_max: f64, (lo, hi): (Vec2, Vec2), horizon: f64) -> f64 {
    let travel = (u_max + d_max) * horizon;
    let coordinates = lo.abs().max().max(hi.abs().max()) + travel;
    margin_floor(u_max, coordinates, crate::geometry::robust_norm(hi - lo), horizon)
}

/// The margin the shield takes when none is given, for an agent of input bound `u_max`:
/// `5e-9 u_max` (1e-9 m at the paper's 0.2 m/step), which covers [`margin_floor`] for scenes
/// within about a million steps of the frame's origin. A scenario that knows its world takes
/// the larger of this and twice its floor.
pub fn default_margin(u_max: f64) -> f64 {
    5e-9 * u_max
}

impl Shape {
    /// The same shape with every size multiplied by `k`.
    pub(crate) fn scaled(&self, k: f64) -> Shape {
        match *self {
            Shape::Disc { radius } => Shape::Disc { radius: radius * k },
            Shape::Box { half } => Shape::Box { half: half * k },
            Shape::Rounded { half, radius } => {
                Shape::Rounded { half: half * k, radius: radius * k }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_unit_is_the_power_of_two_nearest_u_max() {
        assert_eq!(power_of_two_near(0.2), 0.25);
        assert_eq!(power_of_two_near(200.0), 256.0);
        assert_eq!(power_of_two_near(2e5), 262144.0);
        let f = Frame::new(0.2, Vec2::new(5.0, 5.0));
        assert_eq!(f.point(Vec2::new(6.0, 4.0)), Vec2::new(4.0, -4.0));
        assert_eq!(f.caller_vector(f.vector(Vec2::new(0.1, -0.3))), Vec2::new(0.1, -0.3));
    }

    #[test]
    fn the_floor_grows_with_the_coordinates_and_scales_with_the_scene() {
        assert_eq!(ulp(1.0), f64::EPSILON);
        // Case 1: a 10 m world, 300 steps: under the default margin.
        let case1 = margin_floor(0.2, 82.0, 14.2, 300.0);
        assert!(case1 < default_margin(0.2) && case1 > 1e-11, "{case1}");
        // The same a billion metres away: the coordinates' resolution dominates.
        let far = margin_floor(0.2, 1e9, 14.2, 300.0);
        assert!(far > 8.0 * 1.1e-7 && far < 1e-6, "{far}");
        // In micrometres, a million times the floor in metres (within the ulp's factor two).
        let micro = margin_floor(0.2e6, 82e6, 14.2e6, 300.0) / 1e6;
        assert!((micro / case1 - 1.0).abs() < 0.5, "{micro} {case1}");
    }
}
