//! Projections for the exact shield: the closest action to the learner's in an intersection of
//! discs, in closed form.

use crate::geometry::Vec2;

/// A disc `|u - centre| <= radius` in action space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disc {
    /// Centre.
    pub centre: Vec2,
    /// Radius (may be negative: an empty set).
    pub radius: f64,
}

impl Disc {
    /// Whether `u` is in the disc, up to `tol`.
    #[inline]
    pub fn contains(&self, u: Vec2, tol: f64) -> bool {
        (u - self.centre).norm() <= self.radius + tol
    }

    /// The closest point of the disc to `u` (the disc must be non-empty).
    #[inline]
    pub fn project(&self, u: Vec2) -> Vec2 {
        let r = u - self.centre;
        let n = r.norm();
        if n <= self.radius { u } else { self.centre + r * (self.radius.max(0.0) / n) }
    }
}

/// Relative tolerance for membership tests: the projection lands on boundaries, and rounding
/// must not turn a boundary point into a miss.
const TOL: f64 = 1e-12;

/// The closest point to `p` in `a ∩ b`, or `None` when the intersection is empty.
///
/// If `p` is in both, it is the answer. Otherwise the answer lies on the boundary of `a` or of
/// `b`: if the projection onto one disc lies in the other, that projection is the answer;
/// else it is the nearer of the two points where the circles cross.
pub fn project_two(p: Vec2, a: &Disc, b: &Disc) -> Option<Vec2> {
    if a.radius < 0.0 || b.radius < 0.0 {
        return None;
    }
    let tol = TOL * (1.0 + a.radius.max(b.radius));
    if a.contains(p, 0.0) && b.contains(p, 0.0) {
        return Some(p);
    }
    let pa = a.project(p);
    if b.contains(pa, tol) {
        return Some(pa);
    }
    let pb = b.project(p);
    if a.contains(pb, tol) {
        return Some(pb);
    }
    let d = b.centre - a.centre;
    let dist = d.norm();
    if dist > a.radius + b.radius + tol || dist < (a.radius - b.radius).abs() - tol || dist == 0.0 {
        // Disjoint, or one disc inside the other (then a projection above would have worked).
        return None;
    }
    // Circle intersection: along the centre line at `l` from a's centre, `h` off it.
    let l = (a.radius * a.radius - b.radius * b.radius + dist * dist) / (2.0 * dist);
    let h = (a.radius * a.radius - l * l).max(0.0).sqrt();
    let e = d / dist;
    let normal = Vec2::new(-e.y, e.x);
    let base = a.centre + e * l;
    let (q1, q2) = (base + normal * h, base - normal * h);
    Some(if (q1 - p).norm_squared() <= (q2 - p).norm_squared() { q1 } else { q2 })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn disc(x: f64, y: f64, r: f64) -> Disc {
        Disc { centre: Vec2::new(x, y), radius: r }
    }

    #[test]
    fn projections_cover_every_case() {
        let a = disc(0.0, 0.0, 1.0);
        let b = disc(1.5, 0.0, 1.0);
        // Inside both.
        assert_eq!(project_two(Vec2::new(0.75, 0.0), &a, &b), Some(Vec2::new(0.75, 0.0)));
        // Projection onto b lands in a.
        let p = project_two(Vec2::new(3.0, 0.0), &a, &b).unwrap();
        assert!((p - Vec2::new(1.0, 0.0)).norm() < 1e-12);
        // Corner: the nearer crossing point.
        let p = project_two(Vec2::new(0.75, 3.0), &a, &b).unwrap();
        assert!((p - Vec2::new(0.75, (1.0f64 - 0.5625).sqrt())).norm() < 1e-12);
        // Disjoint.
        assert_eq!(project_two(Vec2::zeros(), &a, &disc(3.0, 0.0, 1.0)), None);
        // Nested: the smaller disc decides.
        let p = project_two(Vec2::new(5.0, 0.0), &a, &disc(0.2, 0.0, 0.3)).unwrap();
        assert!((p - Vec2::new(0.5, 0.0)).norm() < 1e-12);
    }
}
