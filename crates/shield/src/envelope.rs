//! Motion envelopes: a convex set a region's centre never leaves, besides its speed bound
//! (`docs/exact-shield.md`, "Motion envelopes"). A road is a segment, a zone a box or a convex
//! polygon. The proof's conditions bound the distance between two regions by the distance
//! between the sets their centres can be in, and these sets are the envelopes intersected with
//! the discs their speeds reach; the functions here give the envelope's part of that.

use smallvec::{SmallVec, smallvec};

use crate::geometry::{Shape, Vec2};

/// Where a region's centre stays.
#[derive(Debug, Clone, PartialEq)]
pub enum Envelope {
    /// On the segment from `from` to `to` (a road).
    Segment {
        /// One end.
        from: Vec2,
        /// The other end.
        to: Vec2,
    },
    /// In the axis-aligned box `[min, max]` (a zone).
    Box {
        /// Lower-left corner.
        min: Vec2,
        /// Upper-right corner.
        max: Vec2,
    },
    /// In the convex polygon with these vertices, in order (either way round).
    Polygon {
        /// Its vertices.
        points: Vec<Vec2>,
    },
}

/// `(b - a) x (p - a)`: positive when `p` is left of the line from `a` to `b`.
fn cross(a: Vec2, b: Vec2, p: Vec2) -> f64 {
    let (u, v) = (b - a, p - a);
    u.x * v.y - u.y * v.x
}

/// The point of the segment `[a, b]` nearest `p`.
fn nearest_on_segment(a: Vec2, b: Vec2, p: Vec2) -> Vec2 {
    let d = b - a;
    let l2 = d.norm_squared();
    if l2 == 0.0 {
        return a;
    }
    let s = ((p - a).dot(&d) / l2).clamp(0.0, 1.0);
    a + d * s
}

/// Whether the segments `[a, b]` and `[c, d]` meet (touching included).
fn segments_meet(a: Vec2, b: Vec2, c: Vec2, d: Vec2) -> bool {
    let (d1, d2) = (cross(c, d, a), cross(c, d, b));
    let (d3, d4) = (cross(a, b, c), cross(a, b, d));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    // Collinear or touching: some end lies on the other segment.
    let on = |p: Vec2, q: Vec2, x: Vec2| (nearest_on_segment(p, q, x) - x).norm() == 0.0;
    on(c, d, a) || on(c, d, b) || on(a, b, c) || on(a, b, d)
}

impl Envelope {
    /// Its name in scenario files and Python.
    pub fn kind(&self) -> &'static str {
        match self {
            Envelope::Segment { .. } => "segment",
            Envelope::Box { .. } => "box",
            Envelope::Polygon { .. } => "polygon",
        }
    }

    /// Its vertices in counter-clockwise order (a segment's two ends). Inline up to eight:
    /// the shield asks for them at every step to check a centre against its envelope.
    pub fn vertices(&self) -> SmallVec<[Vec2; 8]> {
        match self {
            Envelope::Segment { from, to } => smallvec![*from, *to],
            Envelope::Box { min, max } => {
                smallvec![*min, Vec2::new(max.x, min.y), *max, Vec2::new(min.x, max.y)]
            }
            Envelope::Polygon { points } => {
                let mut p: SmallVec<[Vec2; 8]> = points.iter().copied().collect();
                if signed_area(&p) < 0.0 {
                    p.reverse();
                }
                p
            }
        }
    }

    /// Why it is not a usable envelope, if it is not: coordinates not finite, a segment of
    /// length 0, a box without area, a polygon of fewer than 3 points, without area, or not
    /// convex.
    pub fn problem(&self) -> Option<String> {
        let v = match self {
            Envelope::Segment { from, to } => vec![*from, *to],
            Envelope::Box { min, max } => vec![*min, *max],
            Envelope::Polygon { points } => points.clone(),
        };
        if let Some(p) = v.iter().find(|p| !(p.x.is_finite() && p.y.is_finite())) {
            return Some(format!("its points must be finite, not ({}, {})", p.x, p.y));
        }
        match self {
            Envelope::Segment { from, to } if from == to => {
                Some("a segment's ends must differ".into())
            }
            Envelope::Box { min, max } if !(min.x < max.x && min.y < max.y) => {
                Some("a box's min must be below and left of its max".into())
            }
            Envelope::Polygon { points } if points.len() < 3 => {
                Some(format!("a polygon needs at least 3 points, not {}", points.len()))
            }
            Envelope::Polygon { .. } => {
                let p = self.vertices();
                let n = p.len();
                if signed_area(&p) <= 0.0 {
                    return Some("a polygon must enclose an area".into());
                }
                (0..n).any(|i| cross(p[i], p[(i + 1) % n], p[(i + 2) % n]) <= 0.0).then(|| {
                    "a polygon must be convex, its points in order and none repeated or \
                         on a line through its neighbours"
                        .into()
                })
            }
            _ => None,
        }
    }

    /// Whether `p` lies in it or within `tol` of it.
    pub fn contains(&self, p: Vec2, tol: f64) -> bool {
        match self {
            Envelope::Segment { from, to } => (nearest_on_segment(*from, *to, p) - p).norm() <= tol,
            Envelope::Box { min, max } => {
                p.x >= min.x - tol && p.x <= max.x + tol && p.y >= min.y - tol && p.y <= max.y + tol
            }
            Envelope::Polygon { .. } => {
                let v = self.vertices();
                let n = v.len();
                (0..n).all(|i| {
                    let (a, b) = (v[i], v[(i + 1) % n]);
                    cross(a, b, p) >= -tol * (b - a).norm()
                })
            }
        }
    }

    /// The point of it nearest `p` (`p` itself inside).
    pub fn nearest(&self, p: Vec2) -> Vec2 {
        match self {
            Envelope::Segment { from, to } => nearest_on_segment(*from, *to, p),
            Envelope::Box { min, max } => {
                Vec2::new(p.x.clamp(min.x, max.x), p.y.clamp(min.y, max.y))
            }
            Envelope::Polygon { .. } => {
                if self.contains(p, 0.0) {
                    return p;
                }
                let v = self.vertices();
                let n = v.len();
                (0..n)
                    .map(|i| nearest_on_segment(v[i], v[(i + 1) % n], p))
                    .min_by(|a, b| (a - p).norm().total_cmp(&(b - p).norm()))
                    .unwrap_or(p)
            }
        }
    }

    /// The distance from `p` to it (0 inside).
    pub fn distance_to_point(&self, p: Vec2) -> f64 {
        (self.nearest(p) - p).norm()
    }

    /// The distance between it and `other` (0 where they meet).
    pub fn distance(&self, other: &Envelope) -> f64 {
        let (a, b) = (self.vertices(), other.vertices());
        let edges = |v: &[Vec2]| -> Vec<(Vec2, Vec2)> {
            let n = v.len();
            if n == 2 {
                vec![(v[0], v[1])]
            } else {
                (0..n).map(|i| (v[i], v[(i + 1) % n])).collect()
            }
        };
        let (ea, eb) = (edges(&a), edges(&b));
        let crossing = ea.iter().any(|&(p, q)| eb.iter().any(|&(r, s)| segments_meet(p, q, r, s)));
        // One inside the other, without edges meeting.
        let inside =
            (b.len() > 2 && other.contains(a[0], 0.0)) || (a.len() > 2 && self.contains(b[0], 0.0));
        if crossing || inside {
            return 0.0;
        }
        // Disjoint convex sets: the least distance is from a vertex of one to an edge of the
        // other.
        let least = |v: &[Vec2], e: &[(Vec2, Vec2)]| {
            v.iter()
                .flat_map(|&p| {
                    e.iter().map(move |&(r, s)| (nearest_on_segment(r, s, p) - p).norm())
                })
                .fold(f64::INFINITY, f64::min)
        };
        least(&a, &eb).min(least(&b, &ea))
    }

    /// Whether a circle of `radius` around `centre` lies in it (within `tol`).
    pub fn contains_circle(&self, centre: Vec2, radius: f64, tol: f64) -> bool {
        match self {
            Envelope::Segment { .. } => radius <= tol && self.contains(centre, tol),
            Envelope::Box { min, max } => {
                let r = Vec2::new(radius, radius);
                self.contains(centre, tol)
                    && Envelope::Box { min: *min + r, max: *max - r }.contains(centre, tol)
            }
            Envelope::Polygon { .. } => {
                let v = self.vertices();
                let n = v.len();
                (0..n).all(|i| {
                    let (a, b) = (v[i], v[(i + 1) % n]);
                    cross(a, b, centre) / (b - a).norm() >= radius - tol
                })
            }
        }
    }

    /// The envelope with every point mapped by `f` (an affine map of the plane).
    pub fn map(&self, f: impl Fn(Vec2) -> Vec2) -> Envelope {
        match self {
            Envelope::Segment { from, to } => Envelope::Segment { from: f(*from), to: f(*to) },
            Envelope::Box { min, max } => Envelope::Box { min: f(*min), max: f(*max) },
            Envelope::Polygon { points } => {
                Envelope::Polygon { points: points.iter().map(|&p| f(p)).collect() }
            }
        }
    }

    /// The largest coordinate magnitude of its points.
    pub fn extent(&self) -> f64 {
        self.vertices().iter().map(|p| p.x.abs().max(p.y.abs())).fold(0.0, f64::max)
    }
}

impl std::fmt::Display for Envelope {
    /// In words, as `shieldsim check` prints it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let at = |p: &Vec2| format!("({}, {})", p.x, p.y);
        match self {
            Envelope::Segment { from, to } => write!(f, "on the segment {} - {}", at(from), at(to)),
            Envelope::Box { min, max } => write!(f, "in the box {} - {}", at(min), at(max)),
            Envelope::Polygon { points } => {
                write!(f, "in the polygon {}", points.iter().map(at).collect::<Vec<_>>().join(" "))
            }
        }
    }
}

/// The convex hull of `points` (at least one) as an envelope: a point is a segment of length
/// 0, collinear points a segment, else the polygon of the hull's vertices.
pub(crate) fn hull(points: &[Vec2]) -> Envelope {
    let mut p: Vec<Vec2> = points.to_vec();
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup();
    if p.len() <= 2 {
        let (a, b) =
            (p.first().copied().unwrap_or_default(), p.last().copied().unwrap_or_default());
        return Envelope::Segment { from: a, to: b };
    }
    // Andrew's monotone chain, counter-clockwise, collinear points dropped.
    let mut out: Vec<Vec2> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = out.len();
        let iter: Box<dyn Iterator<Item = &Vec2>> =
            if pass == 0 { Box::new(p.iter()) } else { Box::new(p.iter().rev()) };
        for &q in iter {
            while out.len() >= start + 2 && cross(out[out.len() - 2], out[out.len() - 1], q) <= 0.0
            {
                out.pop();
            }
            out.push(q);
        }
        out.pop();
    }
    if out.len() <= 2 {
        // All on one line: its two extremes.
        return Envelope::Segment { from: p[0], to: p[p.len() - 1] };
    }
    Envelope::Polygon { points: out }
}

/// Twice the signed area of the polygon `p` (positive counter-clockwise), computed relative
/// to its first vertex (a polygon a billion metres out keeps its digits).
fn signed_area(p: &[Vec2]) -> f64 {
    let Some(&o) = p.first() else { return 0.0 };
    let n = p.len();
    (1..n.saturating_sub(1)).map(|i| cross(o, p[i], p[i + 1])).sum()
}

/// The farthest any point of `shape` lies from its centre.
pub(crate) fn circumradius(shape: &Shape) -> f64 {
    match *shape {
        Shape::Disc { radius } => radius,
        Shape::Box { half } => half.norm(),
        Shape::Rounded { half, radius } => half.norm() + radius,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> Vec2 {
        Vec2::new(x, y)
    }

    #[test]
    fn problems_are_named() {
        assert!(Envelope::Segment { from: v(1.0, 1.0), to: v(1.0, 1.0) }.problem().is_some());
        assert!(Envelope::Box { min: v(0.0, 0.0), max: v(0.0, 1.0) }.problem().is_some());
        let tri = |c: Vec2| Envelope::Polygon { points: vec![v(0.0, 0.0), v(4.0, 0.0), c] };
        assert!(tri(v(4.0, 3.0)).problem().is_none());
        assert!(tri(v(8.0, 0.0)).problem().unwrap().contains("area"));
        let dent =
            Envelope::Polygon { points: vec![v(0.0, 0.0), v(4.0, 0.0), v(1.0, 1.0), v(0.0, 4.0)] };
        assert!(dent.problem().unwrap().contains("convex"), "{:?}", dent.problem());
        let bow =
            Envelope::Polygon { points: vec![v(0.0, 0.0), v(2.0, 2.0), v(2.0, 0.0), v(0.0, 2.0)] };
        assert!(bow.problem().is_some());
        let nan = Envelope::Segment { from: v(f64::NAN, 0.0), to: v(1.0, 0.0) };
        assert!(nan.problem().unwrap().contains("finite"));
        // Clockwise is fine.
        let cw = Envelope::Polygon { points: vec![v(0.0, 0.0), v(0.0, 3.0), v(4.0, 0.0)] };
        assert!(cw.problem().is_none());
        assert!(cw.contains(v(1.0, 1.0), 0.0) && !cw.contains(v(3.0, 3.0), 0.0));
    }

    #[test]
    fn nearest_points_and_distances() {
        let road = Envelope::Segment { from: v(1.0, 1.5), to: v(9.0, 1.5) };
        assert_eq!(road.nearest(v(5.0, 4.0)), v(5.0, 1.5));
        assert_eq!(road.nearest(v(-1.0, 1.5)), v(1.0, 1.5));
        assert!((road.distance_to_point(v(5.0, 5.0)) - 3.5).abs() < 1e-15);
        let zone = Envelope::Box { min: v(4.0, 4.0), max: v(6.0, 6.0) };
        assert!((road.distance(&zone) - 2.5).abs() < 1e-15);
        assert!((zone.distance(&road) - 2.5).abs() < 1e-15);
        // Crossing segments meet though no end lies on the other.
        let cross = Envelope::Segment { from: v(5.0, 0.0), to: v(5.0, 3.0) };
        assert_eq!(road.distance(&cross), 0.0);
        // A segment inside a polygon, a polygon inside a box.
        let tri = Envelope::Polygon { points: vec![v(0.0, 0.0), v(10.0, 0.0), v(0.0, 10.0)] };
        assert_eq!(tri.distance(&road), 0.0);
        assert_eq!(tri.distance(&zone), 0.0);
        let big = Envelope::Box { min: v(-20.0, -20.0), max: v(20.0, 20.0) };
        assert_eq!(big.distance(&tri), 0.0);
        assert_eq!(tri.nearest(v(6.0, 6.0)), v(5.0, 5.0));
    }

    #[test]
    fn hulls() {
        let h =
            hull(&[v(0.0, 0.0), v(2.0, 0.0), v(1.0, 0.5), v(2.0, 2.0), v(0.0, 2.0), v(1.0, 1.0)]);
        assert_eq!(h.vertices().len(), 4, "{h:?}");
        assert!(h.problem().is_none());
        let line = hull(&[v(0.0, 0.0), v(1.0, 1.0), v(3.0, 3.0), v(2.0, 2.0)]);
        assert_eq!(line, Envelope::Segment { from: v(0.0, 0.0), to: v(3.0, 3.0) });
        let point = hull(&[v(1.0, 2.0), v(1.0, 2.0)]);
        assert_eq!(point.distance_to_point(v(4.0, 6.0)), 5.0);
        assert!((point.distance(&line) - (0.5f64).sqrt()).abs() < 1e-15);
    }

    #[test]
    fn circles_inside() {
        let zone = Envelope::Box { min: v(0.0, 0.0), max: v(10.0, 10.0) };
        assert!(zone.contains_circle(v(5.0, 5.0), 3.0, 0.0));
        assert!(!zone.contains_circle(v(5.0, 8.0), 3.0, 0.0));
        let tri = Envelope::Polygon { points: vec![v(0.0, 0.0), v(10.0, 0.0), v(0.0, 10.0)] };
        assert!(tri.contains_circle(v(2.0, 2.0), 1.9, 0.0));
        assert!(!tri.contains_circle(v(2.0, 2.0), 2.1, 0.0));
        let road = Envelope::Segment { from: v(0.0, 0.0), to: v(9.0, 0.0) };
        assert!(!road.contains_circle(v(5.0, 0.0), 1.0, 0.0));
    }
}
