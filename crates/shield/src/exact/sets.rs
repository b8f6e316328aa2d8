//! The exact shield's one-step sets and the closest point of their intersection
//! (`docs/exact-shield.md`, "The one-step sets and the projection").
//!
//! Every requirement on the next action is a closed set of actions: inside a disc, a box or a
//! rounded box (a box grown by a radius), outside one of those, or on one side of a line. The
//! allowed set is their intersection, convex only while there is no "outside". The closest
//! allowed action to the learner's `p` is found exactly, by enumeration:
//!
//! - `p` itself, when it is allowed;
//! - else the optimum lies on the boundary of the allowed set. Where only one requirement is
//!   active there, it is a critical point of the distance to `p` along that requirement's
//!   boundary: the projection of `p` onto one of its pieces (a segment, a quarter arc, a circle,
//!   a line), clamped to the piece's ends;
//! - where two are active, it is a point where the boundaries of two requirements cross.
//!
//! So the nearest allowed point among those candidates is the answer, and an empty candidate
//! list means an empty set. The projections are tried in order of distance; a crossing is
//! computed only for two pieces that both come nearer to `p` than the best allowed point so
//! far, since every point of a piece is at least as far from `p` as its projection.

use smallvec::SmallVec;

use crate::geometry::{Shape, Vec2, max_abs};

/// Relative tolerance of membership tests: the candidates lie on boundaries, and rounding must
/// not turn a boundary point into a miss.
const TOL: f64 = 1e-12;

/// The points within `radius` of the axis-aligned box `centre ± half`: a disc when `half` is
/// zero, the box itself when `radius` is zero, a rounded box otherwise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rounded {
    /// Centre.
    pub centre: Vec2,
    /// Half sizes of the box, non-negative.
    pub half: Vec2,
    /// How far the box is grown, non-negative.
    pub radius: f64,
}

impl Rounded {
    /// The disc `|u - centre| <= radius`.
    pub fn disc(centre: Vec2, radius: f64) -> Rounded {
        Rounded { centre, half: Vec2::zeros(), radius }
    }

    /// `{u : sd(u) <= level}` for a region of `shape` centred at `centre`, where `sd` is its
    /// signed distance (negative inside): the region grown by `level`, or shrunk by `-level`.
    /// `None` when nothing is left of it.
    pub fn level_set(shape: &Shape, centre: Vec2, level: f64) -> Option<Rounded> {
        match *shape {
            Shape::Disc { radius } => {
                let r = radius + level;
                (r >= 0.0).then(|| Rounded::disc(centre, r))
            }
            Shape::Box { half } if level >= 0.0 => Some(Rounded { centre, half, radius: level }),
            Shape::Box { half } => {
                let h = half.add_scalar(level);
                (h.x >= 0.0 && h.y >= 0.0).then_some(Rounded { centre, half: h, radius: 0.0 })
            }
            Shape::Rounded { half, radius } => {
                let r = radius + level;
                if r >= 0.0 {
                    Some(Rounded { centre, half, radius: r })
                } else {
                    Rounded::level_set(&Shape::Box { half }, centre, r)
                }
            }
        }
    }

    /// The signed distance of `u` to the set (negative inside).
    #[inline]
    pub fn excess(&self, u: Vec2) -> f64 {
        let q = (u - self.centre).abs() - self.half;
        let outside = Vec2::new(q.x.max(0.0), q.y.max(0.0)).norm();
        outside + q.x.max(q.y).min(0.0) - self.radius
    }

    /// The point of the set nearest `p` (`p` itself inside).
    #[inline]
    pub fn nearest(&self, p: Vec2) -> Vec2 {
        let q = self.centre + (p - self.centre).zip_map(&self.half, |d, h| d.clamp(-h, h));
        let d = p - q;
        let n = d.norm();
        if n <= self.radius { p } else { q + d * (self.radius / n) }
    }

    /// The same set moved by `by`.
    #[inline]
    pub fn shifted(self, by: Vec2) -> Rounded {
        Rounded { centre: self.centre + by, ..self }
    }

    fn scale(&self) -> f64 {
        max_abs(self.centre) + self.half.max() + self.radius
    }

    /// The pieces of the boundary, with the constraint index `of`.
    fn pieces(&self, of: usize, out: &mut Pieces) {
        let (c, h, r) = (self.centre, self.half, self.radius);
        if h.x == 0.0 && h.y == 0.0 {
            out.push(Piece { kind: Kind::Arc { centre: c, radius: r, quadrant: None }, of });
            return;
        }
        // Edges, moved out by r: right, left, top, bottom (zero-length ones skipped).
        let edges = [
            (Vec2::new(h.x + r, -h.y), Vec2::new(h.x + r, h.y), h.y),
            (Vec2::new(-h.x - r, -h.y), Vec2::new(-h.x - r, h.y), h.y),
            (Vec2::new(-h.x, h.y + r), Vec2::new(h.x, h.y + r), h.x),
            (Vec2::new(-h.x, -h.y - r), Vec2::new(h.x, -h.y - r), h.x),
        ];
        for (a, b, len) in edges {
            if len > 0.0 {
                out.push(Piece { kind: Kind::Segment { a: c + a, b: c + b }, of });
            }
        }
        if r > 0.0 {
            for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
                let corner = c + Vec2::new(sx * h.x, sy * h.y);
                out.push(Piece {
                    kind: Kind::Arc { centre: corner, radius: r, quadrant: Some((sx, sy)) },
                    of,
                });
            }
        }
    }
}

/// One requirement on the action.
#[derive(Debug, Clone, PartialEq)]
pub enum Constraint {
    /// Inside the set.
    Within(Rounded),
    /// Outside the set (its boundary included).
    Outside(Rounded),
    /// On the side of a line where `normal . u <= offset` (`normal` non-zero).
    Below {
        /// Normal of the line.
        normal: Vec2,
        /// Offset.
        offset: f64,
    },
    /// Outside a convex polygon (its boundary included).
    OutsidePolygon(Box<crate::route::Polygon>),
}

impl Constraint {
    /// How far `u` is from meeting the requirement (`<= 0` when it does), in metres.
    #[inline]
    pub fn violation(&self, u: Vec2) -> f64 {
        match self {
            Constraint::Within(s) => s.excess(u),
            Constraint::Outside(s) => -s.excess(u),
            Constraint::Below { normal, offset } => (normal.dot(&u) - offset) / normal.norm(),
            // The depth has the signed distance's sign, and equals it inside.
            Constraint::OutsidePolygon(p) => -p.depth(u),
        }
    }

    fn scale(&self) -> f64 {
        match self {
            Constraint::Within(s) | Constraint::Outside(s) => s.scale(),
            Constraint::Below { normal, offset } => offset.abs() / normal.norm(),
            Constraint::OutsidePolygon(p) => p.vertices.iter().fold(0.0, |m, v| m.max(max_abs(*v))),
        }
    }

    fn pieces(&self, of: usize, out: &mut Pieces) {
        match self {
            Constraint::Within(s) | Constraint::Outside(s) => s.pieces(of, out),
            Constraint::Below { normal, offset } => {
                let n2 = normal.norm_squared();
                out.push(Piece {
                    kind: Kind::Line {
                        point: normal * (offset / n2),
                        dir: Vec2::new(-normal.y, normal.x),
                    },
                    of,
                });
            }
            Constraint::OutsidePolygon(p) => {
                let m = p.vertices.len();
                for k in 0..m {
                    let (a, b) = (p.vertices[k], p.vertices[(k + 1) % m]);
                    out.push(Piece { kind: Kind::Segment { a, b }, of });
                }
            }
        }
    }
}

/// A piece of a constraint's boundary.
#[derive(Debug, Clone, Copy)]
struct Piece {
    kind: Kind,
    /// Index of the constraint it bounds.
    of: usize,
}

#[derive(Debug, Clone, Copy)]
enum Kind {
    Segment {
        a: Vec2,
        b: Vec2,
    },
    /// A circle, or the quarter of it on the side `(sx, sy)` of its centre.
    Arc {
        centre: Vec2,
        radius: f64,
        quadrant: Option<(f64, f64)>,
    },
    Line {
        point: Vec2,
        dir: Vec2,
    },
}

type Pieces = SmallVec<[Piece; 24]>;

impl Kind {
    /// Whether the piece may meet the axis-aligned box `[lo, hi]` (a quick test: the piece's
    /// own bounding box against it; lines always may).
    fn may_meet(&self, lo: Vec2, hi: Vec2) -> bool {
        let (a, b) = match *self {
            Kind::Segment { a, b } => (a.inf(&b), a.sup(&b)),
            Kind::Arc { centre, radius, .. } => {
                (centre.add_scalar(-radius), centre.add_scalar(radius))
            }
            Kind::Line { .. } => return true,
        };
        a.x <= hi.x && a.y <= hi.y && b.x >= lo.x && b.y >= lo.y
    }

    /// The closest point of the piece to `p`.
    fn project(&self, p: Vec2) -> Vec2 {
        match *self {
            Kind::Segment { a, b } => {
                let d = b - a;
                let t = ((p - a).dot(&d) / d.norm_squared()).clamp(0.0, 1.0);
                a + d * t
            }
            Kind::Arc { centre, radius, quadrant } => {
                let r = p - centre;
                let n = r.norm();
                let q = if n > 0.0 {
                    centre + r * (radius / n)
                } else {
                    centre + Vec2::new(radius, 0.0)
                };
                match quadrant {
                    Some((sx, sy)) if !in_quadrant(q - centre, sx, sy, 0.0) => {
                        let (e1, e2) = (
                            centre + Vec2::new(sx * radius, 0.0),
                            centre + Vec2::new(0.0, sy * radius),
                        );
                        if (e1 - p).norm_squared() <= (e2 - p).norm_squared() { e1 } else { e2 }
                    }
                    _ => q,
                }
            }
            Kind::Line { point, dir } => point + dir * ((p - point).dot(&dir) / dir.norm_squared()),
        }
    }

    /// Whether a point known to lie on the piece's circle or line lies on the piece itself,
    /// up to `tol` (lenient: a candidate found by mistake is only checked, never trusted).
    fn holds(&self, q: Vec2, tol: f64) -> bool {
        match *self {
            Kind::Segment { a, b } => {
                let d = b - a;
                let t = (q - a).dot(&d) / d.norm_squared();
                let slack = tol / d.norm();
                (-slack..=1.0 + slack).contains(&t)
            }
            Kind::Arc { centre, quadrant: Some((sx, sy)), .. } => {
                in_quadrant(q - centre, sx, sy, tol)
            }
            Kind::Arc { quadrant: None, .. } | Kind::Line { .. } => true,
        }
    }

    /// The line through the piece (`point + s dir`), for segments and lines.
    fn line(&self) -> Option<(Vec2, Vec2)> {
        match *self {
            Kind::Segment { a, b } => Some((a, b - a)),
            Kind::Line { point, dir } => Some((point, dir)),
            Kind::Arc { .. } => None,
        }
    }
}

#[inline]
fn in_quadrant(r: Vec2, sx: f64, sy: f64, tol: f64) -> bool {
    r.x * sx >= -tol && r.y * sy >= -tol
}

/// Where two pieces cross (at most two points).
fn crossings(a: &Kind, b: &Kind, tol: f64) -> SmallVec<[Vec2; 2]> {
    let mut out = SmallVec::new();
    match (a.line(), b.line()) {
        (Some((p, d)), Some((q, e))) => {
            let det = d.x * e.y - d.y * e.x;
            let scale = d.norm() * e.norm();
            if det.abs() > 1e-14 * scale {
                let w = q - p;
                let s = (w.x * e.y - w.y * e.x) / det;
                out.push(p + d * s);
            }
        }
        (Some((p, d)), None) => line_circle(p, d, b, &mut out),
        (None, Some((q, e))) => line_circle(q, e, a, &mut out),
        (None, None) => {
            if let (
                Kind::Arc { centre: c1, radius: r1, .. },
                Kind::Arc { centre: c2, radius: r2, .. },
            ) = (*a, *b)
            {
                circle_circle(c1, r1, c2, r2, &mut out);
            }
        }
    }
    out.retain(|q| a.holds(*q, tol) && b.holds(*q, tol));
    out
}

fn line_circle(p: Vec2, d: Vec2, arc: &Kind, out: &mut SmallVec<[Vec2; 2]>) {
    let Kind::Arc { centre, radius, .. } = *arc else { return };
    let dd = d.norm_squared();
    // Foot of the perpendicular from the centre, then +- along the line.
    let foot = p + d * ((centre - p).dot(&d) / dd);
    let h2 = radius * radius - (foot - centre).norm_squared();
    if h2 < -1e-12 * radius * radius {
        return;
    }
    let h = h2.max(0.0).sqrt() / dd.sqrt();
    out.push(foot + d * h);
    if h > 0.0 {
        out.push(foot - d * h);
    }
}

fn circle_circle(c1: Vec2, r1: f64, c2: Vec2, r2: f64, out: &mut SmallVec<[Vec2; 2]>) {
    let d = c2 - c1;
    let dist = d.norm();
    let slack = 1e-12 * (r1 + r2);
    if dist == 0.0 || dist > r1 + r2 + slack || dist < (r1 - r2).abs() - slack {
        return;
    }
    // Along the centre line at `l` from c1, `h` off it.
    let l = (r1 * r1 - r2 * r2 + dist * dist) / (2.0 * dist);
    let h = (r1 * r1 - l * l).max(0.0).sqrt();
    let e = d / dist;
    let n = Vec2::new(-e.y, e.x);
    let base = c1 + e * l;
    out.push(base + n * h);
    if h > 0.0 {
        out.push(base - n * h);
    }
}

/// The closest point to `p` of the intersection of `constraints`, or `None` when it is empty.
/// The answer meets every constraint to a relative tolerance of about `1e-12` of the sizes
/// involved (it lies on their boundaries, up to rounding); the shield's margin covers that.
pub fn project(p: Vec2, constraints: &[Constraint]) -> Option<Vec2> {
    // Two discs (the input disc and a disc to reach, the common case): the closed form.
    if let [Constraint::Within(a), Constraint::Within(b)] = constraints
        && a.half == Vec2::zeros()
        && b.half == Vec2::zeros()
    {
        let disc = |s: &Rounded| Disc { centre: s.centre, radius: s.radius };
        return project_two(p, &disc(a), &disc(b));
    }
    let scale = constraints.iter().fold(1.0 + max_abs(p), |m, c| m.max(c.scale()));
    let tol = TOL * scale;
    let allowed = |u: Vec2| constraints.iter().all(|c| c.violation(u) <= tol);
    if allowed(p) {
        return Some(p);
    }
    // Every allowed point lies in the bounding box of each "within" set: pieces that cannot
    // reach the intersection of those boxes hold no candidate.
    let (mut lo, mut hi) = (Vec2::repeat(f64::NEG_INFINITY), Vec2::repeat(f64::INFINITY));
    for c in constraints {
        if let Constraint::Within(s) = c {
            let ext = s.half.add_scalar(s.radius + tol);
            lo = lo.sup(&(s.centre - ext));
            hi = hi.inf(&(s.centre + ext));
        }
    }
    if lo.x > hi.x || lo.y > hi.y {
        return None;
    }
    let mut pieces = Pieces::new();
    for (i, c) in constraints.iter().enumerate() {
        let start = pieces.len();
        c.pieces(i, &mut pieces);
        let mut k = start;
        while k < pieces.len() {
            if pieces[k].kind.may_meet(lo, hi) {
                k += 1;
            } else {
                pieces.remove(k);
            }
        }
    }
    // Each piece with its projection and that projection's squared distance, nearest first.
    let mut near: SmallVec<[(f64, Vec2, usize); 24]> = pieces
        .iter()
        .enumerate()
        .map(|(k, piece)| {
            let q = piece.kind.project(p);
            ((q - p).norm_squared(), q, k)
        })
        .collect();
    near.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut best: Option<(f64, Vec2)> =
        near.iter().find(|(_, q, _)| allowed(*q)).map(|&(d, q, _)| (d, q));
    // Crossings of pieces of two different constraints, both nearer than the best so far.
    for i in 0..near.len() {
        if best.is_some_and(|(d, _)| near[i].0 >= d) {
            break;
        }
        for j in 0..i {
            if best.is_some_and(|(d, _)| near[i].0 >= d) {
                break;
            }
            let (a, b) = (&pieces[near[i].2], &pieces[near[j].2]);
            if a.of == b.of {
                continue;
            }
            for q in crossings(&a.kind, &b.kind, tol) {
                let d = (q - p).norm_squared();
                if best.is_none_or(|(bd, _)| d < bd) && allowed(q) {
                    best = Some((d, q));
                }
            }
        }
    }
    best.map(|(_, q)| q)
}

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

/// The closest point to `p` in `a ∩ b`, or `None` when the intersection is empty: the common
/// case of [`project`] (the input disc and the first event's disc), without building pieces.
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

    fn v(x: f64, y: f64) -> Vec2 {
        Vec2::new(x, y)
    }

    fn disc(x: f64, y: f64, r: f64) -> Disc {
        Disc { centre: v(x, y), radius: r }
    }

    #[test]
    fn two_disc_projections_cover_every_case() {
        let a = disc(0.0, 0.0, 1.0);
        let b = disc(1.5, 0.0, 1.0);
        // Inside both.
        assert_eq!(project_two(v(0.75, 0.0), &a, &b), Some(v(0.75, 0.0)));
        // Projection onto b lands in a.
        let p = project_two(v(3.0, 0.0), &a, &b).unwrap();
        assert!((p - v(1.0, 0.0)).norm() < 1e-12);
        // Corner: the nearer crossing point.
        let p = project_two(v(0.75, 3.0), &a, &b).unwrap();
        assert!((p - v(0.75, (1.0f64 - 0.5625).sqrt())).norm() < 1e-12);
        // Disjoint.
        assert_eq!(project_two(Vec2::zeros(), &a, &disc(3.0, 0.0, 1.0)), None);
        // Nested: the smaller disc decides.
        let p = project_two(v(5.0, 0.0), &a, &disc(0.2, 0.0, 0.3)).unwrap();
        assert!((p - v(0.5, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn level_sets_grow_and_shrink_boxes_as_boxes() {
        let b = Shape::Box { half: v(1.0, 0.5) };
        let grown = Rounded::level_set(&b, v(0.0, 0.0), 0.2).unwrap();
        assert_eq!(grown, Rounded { centre: v(0.0, 0.0), half: v(1.0, 0.5), radius: 0.2 });
        // The grown box's corner is rounded: (1.2, 0.7) is outside, (1.1, 0.6) inside.
        assert!(grown.excess(v(1.2, 0.7)) > 0.0 && grown.excess(v(1.1, 0.6)) < 0.0);
        let shrunk = Rounded::level_set(&b, v(0.0, 0.0), -0.2).unwrap();
        assert_eq!(shrunk.half, v(0.8, 0.3));
        // Its corner stays a corner.
        assert!(shrunk.excess(v(0.8, 0.3)).abs() < 1e-15);
        assert_eq!(Rounded::level_set(&b, v(0.0, 0.0), -0.6), None);
        assert_eq!(Rounded::level_set(&Shape::Disc { radius: 0.5 }, v(1.0, 1.0), -0.6), None);
    }

    #[test]
    fn projection_onto_a_box_corner_and_around_a_disc() {
        let input = Constraint::Within(Rounded::disc(Vec2::zeros(), 1.0));
        let keep =
            Constraint::Within(Rounded { centre: v(0.5, 0.5), half: v(0.2, 0.2), radius: 0.0 });
        // From the origin the nearest point of the box is its lower-left corner.
        let u = project(Vec2::zeros(), &[input.clone(), keep]).unwrap();
        assert!((u - v(0.3, 0.3)).norm() < 1e-12, "{u:?}");
        // Outside a disc: the point inside is pushed radially to the circle.
        let avoid = Constraint::Outside(Rounded::disc(v(0.2, 0.0), 0.5));
        let u = project(Vec2::zeros(), &[input.clone(), avoid.clone()]).unwrap();
        assert!((u - v(-0.3, 0.0)).norm() < 1e-12, "{u:?}");
        // A ring with nothing left: the avoid disc covers the input disc.
        let cover = Constraint::Outside(Rounded::disc(Vec2::zeros(), 1.5));
        assert_eq!(project(Vec2::zeros(), &[input.clone(), cover]), None);
        // The half-plane x <= -0.5 with the input disc and the avoid disc.
        let left = Constraint::Below { normal: v(1.0, 0.0), offset: -0.5 };
        let u = project(v(0.0, 0.1), &[input, avoid, left]).unwrap();
        assert!((u - v(-0.5, 0.1)).norm() < 1e-12, "{u:?}");
    }
}
