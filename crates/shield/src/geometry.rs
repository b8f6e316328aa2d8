//! Region shapes, signed distances and the worst-case distances of the paper (eqs. 6-7).

use nalgebra::Vector2;

/// A point or vector in the plane (metres).
pub type Vec2 = Vector2<f64>;

/// `|v|` without overflow: `v.norm()` (to the bit) where that is finite, and finite for every
/// finite `v`, where `v.norm()` is `inf` once a component passes about `1.3e154`.
#[inline]
pub fn robust_norm(v: Vec2) -> f64 {
    let n = v.norm();
    if n.is_finite() { n } else { scaled_norm(v) }
}

/// The larger of `|v.x|` and `|v.y|`: `v.abs().max()` for a `v` without NaN, as one select.
/// `f64::max`'s care for NaN costs a few instructions each time, and the tolerances of the
/// step's tests (routes, projections, the carried aim) read this at every step from inputs
/// the shield has checked to be finite.
#[inline(always)]
pub(crate) fn max_abs(v: Vec2) -> f64 {
    let (x, y) = (v.x.abs(), v.y.abs());
    if x >= y { x } else { y }
}

#[cold]
#[inline(never)]
fn scaled_norm(v: Vec2) -> f64 {
    let m = v.x.abs().max(v.y.abs());
    if m.is_finite() { m * (v / m).norm() } else { m }
}

/// The shape of a region, centred on the region's (moving) centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A disc of the given radius.
    Disc {
        /// Radius (m), positive.
        radius: f64,
    },
    /// An axis-aligned box with the given half extents.
    Box {
        /// Half width and half height (m), positive.
        half: Vec2,
    },
    /// The points within `radius` of an axis-aligned box: what the shield aims at inside a
    /// box region (the box shrunk by its clearance and grown back with round corners, so that
    /// closing in at full speed lowers the distance to it at full speed right up to entry;
    /// `docs/exact-shield.md`).
    Rounded {
        /// Half extents of the inner box (m), non-negative.
        half: Vec2,
        /// How far it is grown (m), positive.
        radius: f64,
    },
}

impl std::fmt::Display for Shape {
    /// In words: "disc of radius 0.5", "box of half sizes 1 x 2".
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Shape::Disc { radius } => write!(f, "disc of radius {radius}"),
            Shape::Box { half } => write!(f, "box of half sizes {} x {}", half.x, half.y),
            Shape::Rounded { half, radius } => {
                write!(f, "box of half sizes {} x {} rounded by {radius}", half.x, half.y)
            }
        }
    }
}

impl Shape {
    /// Signed distance from `x` to the region centred at `centre`: negative inside.
    #[inline(always)]
    pub fn signed_distance(&self, centre: Vec2, x: Vec2) -> f64 {
        match *self {
            Shape::Disc { radius } => (x - centre).norm() - radius,
            Shape::Box { half } => box_distance(half, x - centre),
            Shape::Rounded { half, radius } => box_distance(half, x - centre) - radius,
        }
    }

    /// Gradient of [`signed_distance`](Self::signed_distance) with respect to `x` (a unit
    /// vector almost everywhere; zero at a disc's centre). The gradient with respect to the
    /// centre is its negative.
    #[inline]
    pub fn signed_distance_gradient(&self, centre: Vec2, x: Vec2) -> Vec2 {
        let r = x - centre;
        match *self {
            Shape::Disc { .. } => {
                let n = r.norm();
                if n > 0.0 { r / n } else { Vec2::zeros() }
            }
            Shape::Box { half } | Shape::Rounded { half, .. } => {
                let q = r.abs() - half;
                let sign = Vec2::new(r.x.signum(), r.y.signum());
                if q.x > 0.0 || q.y > 0.0 {
                    let o = Vec2::new(q.x.max(0.0), q.y.max(0.0));
                    o.component_mul(&sign) / o.norm()
                } else if q.x > q.y {
                    Vec2::new(sign.x, 0.0)
                } else {
                    Vec2::new(0.0, sign.y)
                }
            }
        }
    }

    /// Whether `x` is in the region (boundary included).
    #[inline]
    pub fn contains(&self, centre: Vec2, x: Vec2) -> bool {
        self.signed_distance(centre, x) <= 0.0
    }

    /// The region's signal for the STL monitor: positive inside, `radius - |x - c|` for a disc.
    #[inline]
    pub fn membership(&self, centre: Vec2, x: Vec2) -> f64 {
        -self.signed_distance(centre, x)
    }

    /// Radius of the largest disc around the centre inside the region.
    pub fn inner_radius(&self) -> f64 {
        match *self {
            Shape::Disc { radius } => radius,
            Shape::Box { half } => half.x.min(half.y),
            Shape::Rounded { half, radius } => half.x.min(half.y) + radius,
        }
    }

    /// Checks the shape's numbers: positive and finite.
    pub fn is_valid(&self) -> bool {
        match *self {
            Shape::Disc { radius } => radius.is_finite() && radius > 0.0,
            Shape::Box { half } => half.iter().all(|h| h.is_finite() && *h > 0.0),
            Shape::Rounded { half, radius } => {
                half.iter().all(|h| h.is_finite() && *h >= 0.0)
                    && radius.is_finite()
                    && radius > 0.0
            }
        }
    }
}

/// The signed distance from `r` (relative to the centre) to the box of half extents `half`.
#[inline]
fn box_distance(half: Vec2, r: Vec2) -> f64 {
    let q = r.abs() - half;
    let outside = Vec2::new(q.x.max(0.0), q.y.max(0.0)).norm();
    outside + q.x.max(q.y).min(0.0)
}

/// `Dist_wc(x, P, tau) = Dist(x, P) + v_P * tau` (paper eq. 6).
#[inline]
pub fn worst_case_distance(shape: &Shape, centre: Vec2, v_max: f64, x: Vec2, tau: f64) -> f64 {
    shape.signed_distance(centre, x) + v_max * tau
}

/// `sup_{x in A} inf_{y in B} |x - y|`: how far the agent may have to travel from anywhere in
/// `A` to reach `B` (the static part of paper eq. 7), with its gradients with respect to the
/// centre of `A` and the centre of `B`.
///
/// The distance to a convex set is convex, so over a box its maximum is at a corner; over a
/// disc of radius `r` around `c` it is `max(0, sd(c, B) + r)`, which for two discs is the
/// paper's `max(0, |c_a - c_b| + r_a - r_b)`.
pub fn sup_inf(a: &Shape, ca: Vec2, b: &Shape, cb: Vec2) -> (f64, Vec2, Vec2) {
    // The farthest point of `a` from `b`: its centre for a disc, a corner of its box otherwise
    // (the rounded box's corner discs add their radius), with the distance from there.
    let farthest = |half: Vec2| {
        corners(half)
            .iter()
            .map(|o| (b.signed_distance(cb, ca + o), ca + o))
            .fold((f64::NEG_INFINITY, ca), |best, c| if c.0 > best.0 { c } else { best })
    };
    let (value, point) = match *a {
        Shape::Disc { radius } => (b.signed_distance(cb, ca) + radius, ca),
        Shape::Box { half } => farthest(half),
        Shape::Rounded { half, radius } => {
            let (d, p) = farthest(half);
            (d + radius, p)
        }
    };
    if value <= 0.0 {
        return (0.0, Vec2::zeros(), Vec2::zeros());
    }
    let g = b.signed_distance_gradient(cb, point);
    (value, g, -g)
}

/// The four corners of the box `± half`.
#[inline]
fn corners(half: Vec2) -> [Vec2; 4] {
    [
        Vec2::new(half.x, half.y),
        Vec2::new(-half.x, half.y),
        Vec2::new(half.x, -half.y),
        Vec2::new(-half.x, -half.y),
    ]
}

/// The value of [`sup_inf`] alone (the barrier chain's inner loop needs no gradient).
#[inline]
pub fn sup_inf_value(a: &Shape, ca: Vec2, b: &Shape, cb: Vec2) -> f64 {
    if let (Shape::Disc { radius: ra }, Shape::Disc { radius: rb }) = (a, b) {
        return (((ca - cb).norm() - rb) + ra).max(0.0);
    }
    sup_signed_distance(a, ca, b, cb).max(0.0)
}

/// `sup_{x in A} sd_B(x)`: the largest signed distance to `B` of a point of `A`, negative when
/// `A` lies inside `B` with that much room to spare. Exact but for a disc `A` in a box `B`,
/// where it is the upper bound `sd_B(c_A) + r_A` (the signed distance is 1-Lipschitz).
#[inline]
pub fn sup_signed_distance(a: &Shape, ca: Vec2, b: &Shape, cb: Vec2) -> f64 {
    match (*a, *b) {
        (Shape::Disc { radius: ra }, Shape::Disc { radius: rb }) => ((ca - cb).norm() - rb) + ra,
        (Shape::Disc { radius }, _) => b.signed_distance(cb, ca) + radius,
        (Shape::Box { half }, _) => corner_sup(half, ca, b, cb),
        (Shape::Rounded { half, radius }, _) => corner_sup(half, ca, b, cb) + radius,
    }
}

/// The largest signed distance to `b` of a corner of the box `ca ± half`.
#[inline]
fn corner_sup(half: Vec2, ca: Vec2, b: &Shape, cb: Vec2) -> f64 {
    corners(half).iter().map(|o| b.signed_distance(cb, ca + o)).fold(f64::NEG_INFINITY, f64::max)
}

/// `Dist_wc(P_i, P_j, tau_i, tau_j) = sup inf + v_i tau_i + v_j tau_j` (paper eq. 7).
pub fn worst_case_pair_distance(a: (&Shape, Vec2, f64, f64), b: (&Shape, Vec2, f64, f64)) -> f64 {
    let (sa, ca, va, ta) = a;
    let (sb, cb, vb, tb) = b;
    sup_inf(sa, ca, sb, cb).0 + va * ta + vb * tb
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> Vec2 {
        Vec2::new(x, y)
    }

    #[test]
    fn disc_distances_follow_the_paper() {
        let a = Shape::Disc { radius: 0.5 };
        let b = Shape::Disc { radius: 0.2 };
        assert_eq!(a.signed_distance(v(0.0, 0.0), v(3.0, 4.0)), 4.5);
        assert!((sup_inf(&a, v(0.0, 0.0), &b, v(3.0, 4.0)).0 - (5.0 + 0.5 - 0.2)).abs() < 1e-15);
        // A inside B with room to spare: every point of A is in B.
        let big = Shape::Disc { radius: 2.0 };
        assert_eq!(sup_inf(&a, v(0.0, 0.0), &big, v(0.5, 0.0)).0, 0.0);
        assert_eq!(worst_case_distance(&a, v(0.0, 0.0), 0.1, v(3.0, 4.0), 10.0), 5.5);
    }

    #[test]
    fn box_distances() {
        let b = Shape::Box { half: v(1.0, 0.5) };
        let c = v(0.0, 0.0);
        assert_eq!(b.signed_distance(c, v(3.0, 0.0)), 2.0);
        assert_eq!(b.signed_distance(c, v(0.0, 0.0)), -0.5);
        assert!((b.signed_distance(c, v(4.0, 4.5)) - 5.0).abs() < 1e-15);
        assert_eq!(b.signed_distance_gradient(c, v(4.0, 4.5)), v(0.6, 0.8));
        assert_eq!(b.signed_distance_gradient(c, v(0.9, 0.1)), v(1.0, 0.0));
        // Box to disc: the far corner of the box decides.
        let d = Shape::Disc { radius: 1.0 };
        let (s, ga, gb) = sup_inf(&b, c, &d, v(5.0, 0.0));
        assert_eq!(s, sup_inf_value(&b, c, &d, v(5.0, 0.0)));
        assert!((s - ((6.0f64).hypot(0.5) - 1.0)).abs() < 1e-12);
        assert!((ga + gb).norm() < 1e-15);
    }
}

/// A number as messages print it: four significant digits, in scientific form outside
/// `[1e-3, 1e6)` (a barrier of `-1e300` prints as `-1.000e300`, not with 300 digits).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Short(pub f64);

impl std::fmt::Display for Short {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let x = self.0;
        let a = x.abs();
        if x == 0.0 || !x.is_finite() {
            write!(f, "{x}")
        } else if (1e-3..1e6).contains(&a) {
            // Digits after the point for four significant ones, trailing zeros dropped.
            let digits = (3 - a.log10().floor() as i32).max(0) as usize;
            let s = format!("{x:.digits$}");
            let s =
                if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.') } else { &s };
            f.write_str(s)
        } else {
            write!(f, "{x:.3e}")
        }
    }
}

#[cfg(test)]
mod short_tests {
    use super::Short;

    #[test]
    fn short_numbers_keep_four_digits() {
        let cases = [
            (-1e300, "-1.000e300"),
            (0.0, "0"),
            (-34.7, "-34.7"),
            (0.123456, "0.1235"),
            (1234.5678, "1235"),
            (2.5e-7, "2.500e-7"),
            (f64::NEG_INFINITY, "-inf"),
            (1.0, "1"),
        ];
        for (x, want) in cases {
            assert_eq!(Short(x).to_string(), want, "{x}");
        }
    }
}
