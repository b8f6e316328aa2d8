//! Routes around the regions to avoid (`docs/exact-shield.md`, "Regions to avoid with visits").
//!
//! Each region to avoid, grown by its clearance `d_max + w + margin`, is replaced by the
//! octagon around it (eight supporting lines at multiples of 45°): a convex polygon that holds
//! the grown region, so that staying outside the octagon keeps the agent out of the region
//! whatever the disturbance and the region's move. Among such polygons the shortest path from
//! a point to a convex target is a polyline through polygon vertices, computed here on the
//! graph of tangents and bitangents ([`Zones::route`]); its length is the geodesic distance
//! `D`. The barrier's first leg uses
//!
//! ```text
//! M(x) = D(y) + |y - x|   for a point y outside every octagon with |y - x| <= r
//! ```
//!
//! with `r` the most the disturbance and a region's move can push the agent into an octagon in
//! one step: a point inside an octagon is credited with the push it can undo. The shield
//! carries `y` over from the last step's aim ([`Zones::base`]); without it, [`Zones::measure`]
//! takes the least `D(y) + |y - x|` over finitely many candidates, an upper bound on the least
//! over all such `y` (any valid `y` serves the proof). [`witness`] gives the point a step of
//! `u_max` takes along the route from `y`: the action the guarantee's proof exhibits.

use smallvec::SmallVec;

use crate::geometry::{Shape, Vec2, max_abs};

/// Relative tolerance of the visibility tests (touching a polygon is not entering it).
const TOL: f64 = 1e-12;

/// A convex polygon, counter-clockwise, with at most eight vertices (and, kept with them, each
/// edge's outward normal and offset, and a disc that holds it).
#[derive(Debug, Clone, PartialEq)]
pub struct Polygon {
    /// Vertices, counter-clockwise.
    pub vertices: SmallVec<[Vec2; 8]>,
    /// Edge `k` (from vertex `k` to `k + 1`): `normals[k] . y <= offsets[k]` inside (the
    /// first `vertices.len()` entries; fixed arrays, which the hot loops index without the
    /// inline-or-heap test of a `SmallVec`).
    normals: [Vec2; 8],
    offsets: [f64; 8],
    /// The centre and radius of a disc that holds it.
    centre: Vec2,
    radius: f64,
}

/// How far `shape` (centred at the origin) reaches in the unit direction `n`.
fn support(shape: &Shape, n: Vec2) -> f64 {
    match *shape {
        Shape::Disc { radius } => radius,
        Shape::Box { half } => n.x.abs() * half.x + n.y.abs() * half.y,
        Shape::Rounded { half, radius } => n.x.abs() * half.x + n.y.abs() * half.y + radius,
    }
}

impl Polygon {
    /// The octagon around `shape` at `centre` grown by `grow`: the eight half-planes
    /// `n_k . (y - centre) <= support(n_k) + grow` with `n_k` at `k * 45°`.
    pub fn around(shape: &Shape, centre: Vec2, grow: f64) -> Polygon {
        let normals: [Vec2; 8] = std::array::from_fn(|k| {
            let a = k as f64 * std::f64::consts::FRAC_PI_4;
            Vec2::new(a.cos(), a.sin())
        });
        let offsets: [f64; 8] = std::array::from_fn(|k| support(shape, normals[k]) + grow);
        let mut vertices: SmallVec<[Vec2; 8]> = SmallVec::new();
        let scale = 1.0 + offsets.iter().fold(0.0f64, |m, o| m.max(o.abs()));
        for k in 0..8 {
            let (n1, n2) = (normals[k], normals[(k + 1) % 8]);
            let (h1, h2) = (offsets[k], offsets[(k + 1) % 8]);
            let det = n1.x * n2.y - n1.y * n2.x;
            let v = Vec2::new((h1 * n2.y - h2 * n1.y) / det, (n1.x * h2 - n2.x * h1) / det);
            // A box's corner makes two vertices meet: keep one.
            if vertices.last().is_none_or(|&last: &Vec2| (last - v).norm() > 1e-12 * scale) {
                vertices.push(v);
            }
        }
        if vertices.len() > 1
            && (vertices[0] - vertices[vertices.len() - 1]).norm() <= 1e-12 * scale
        {
            vertices.pop();
        }
        for v in &mut vertices {
            *v += centre;
        }
        Polygon::from_vertices(vertices)
    }

    /// The polygon of these vertices (convex, counter-clockwise).
    fn from_vertices(vertices: SmallVec<[Vec2; 8]>) -> Polygon {
        let m = vertices.len();
        assert!(m <= 8, "a polygon of the routes has at most eight vertices");
        let (mut normals, mut offsets) = ([Vec2::zeros(); 8], [0.0; 8]);
        for k in 0..m {
            let (a, b) = (vertices[k], vertices[(k + 1) % m]);
            let d = b - a;
            let n = Vec2::new(d.y, -d.x) / d.norm();
            normals[k] = n;
            offsets[k] = n.dot(&a);
        }
        let centre = vertices.iter().fold(Vec2::zeros(), |s, v| s + v) / m.max(1) as f64;
        let radius = vertices.iter().fold(0.0f64, |r, v| r.max((v - centre).norm()));
        Polygon { vertices, normals, offsets, centre, radius }
    }

    /// The same polygon moved by `by`.
    pub fn translated(&self, by: Vec2) -> Polygon {
        let mut moved = self.clone();
        moved.translate_from(self, by);
        moved
    }

    /// Becomes `origin` moved by `by` (the same arithmetic as [`translated`](Self::translated),
    /// in place: `origin` must have as many vertices).
    pub fn translate_from(&mut self, origin: &Polygon, by: Vec2) {
        debug_assert_eq!(self.vertices.len(), origin.vertices.len());
        for (v, o) in self.vertices.iter_mut().zip(&origin.vertices) {
            *v = o + by;
        }
        self.normals = origin.normals;
        self.offsets = std::array::from_fn(|k| origin.offsets[k] + origin.normals[k].dot(&by));
        self.centre = origin.centre + by;
        self.radius = origin.radius;
    }

    /// The squared distance from the segment `[a, b]` to the holding disc's centre.
    #[inline]
    fn centre_distance_squared(&self, a: Vec2, b: Vec2) -> f64 {
        let d = b - a;
        let t =
            ((self.centre - a).dot(&d) / d.norm_squared().max(f64::MIN_POSITIVE)).clamp(0.0, 1.0);
        (a + d * t - self.centre).norm_squared()
    }

    /// Whether the segment `[a, b]` passes beyond `within` of the holding disc (then it is that
    /// far from the polygon), without a square root.
    #[inline]
    fn clear_of_disc(&self, a: Vec2, b: Vec2, within: f64) -> bool {
        let r = self.radius + within;
        r < 0.0 || self.centre_distance_squared(a, b) > r * r
    }

    fn edge(&self, k: usize) -> (Vec2, Vec2) {
        (self.vertices[k], self.vertices[(k + 1) % self.vertices.len()])
    }

    /// Every edge's outward unit normal and offset.
    #[inline]
    fn planes(&self) -> impl Iterator<Item = (&Vec2, &f64)> {
        let m = self.vertices.len();
        self.normals[..m].iter().zip(&self.offsets[..m])
    }

    /// The outward unit normal of edge `k` and its offset (`n . y <= offset` inside).
    #[inline]
    fn half_plane(&self, k: usize) -> (Vec2, f64) {
        (self.normals[k], self.offsets[k])
    }

    /// The signed distance of `p` to the polygon (negative inside).
    pub fn signed_distance(&self, p: Vec2) -> f64 {
        let n = self.vertices.len();
        let inside = (0..n).map(|k| {
            let (nk, o) = self.half_plane(k);
            nk.dot(&p) - o
        });
        let depth = inside.fold(f64::NEG_INFINITY, f64::max);
        if depth <= 0.0 {
            return depth;
        }
        (0..n)
            .map(|k| {
                let (a, b) = self.edge(k);
                let d = b - a;
                let t = ((p - a).dot(&d) / d.norm_squared()).clamp(0.0, 1.0);
                (a + d * t - p).norm()
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// How far `p` is past the farthest edge line: the signed distance inside, a lower bound
    /// on it outside (with the same sign), without a square root.
    #[inline]
    pub fn depth(&self, p: Vec2) -> f64 {
        self.planes().fold(f64::NEG_INFINITY, |m, (n, o)| m.max(n.dot(&p) - o))
    }

    /// Whether `p` is outside the polygon, up to `tol` (beyond one edge line): first against
    /// the disc that holds it, then edge by edge until one says so.
    #[inline]
    pub fn holds_outside(&self, p: Vec2, tol: f64) -> bool {
        let r = self.radius + tol;
        (p - self.centre).norm_squared() > r * r
            || self.planes().any(|(n, o)| n.dot(&p) - o >= -tol)
    }

    /// The nearest point of the polygon's boundary to `p`.
    pub fn nearest_boundary(&self, p: Vec2) -> Vec2 {
        let n = self.vertices.len();
        (0..n)
            .map(|k| {
                let (a, b) = self.edge(k);
                let d = b - a;
                let t = ((p - a).dot(&d) / d.norm_squared()).clamp(0.0, 1.0);
                a + d * t
            })
            .min_by(|q, r| (q - p).norm_squared().total_cmp(&(r - p).norm_squared()))
            .unwrap_or(p)
    }

    /// Whether the segment `[a, b]` enters the polygon's interior (running along an edge or
    /// through a vertex does not).
    pub fn blocks(&self, a: Vec2, b: Vec2) -> bool {
        if self.clear_of_disc(a, b, 0.0) {
            return false;
        }
        let d = b - a;
        let scale = 1.0 + max_abs(a) + max_abs(b);
        let tol = TOL * scale;
        let flat = f64::EPSILON * d.norm();
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        for (nk, o) in self.planes() {
            // f(t) = nk . (a + t d) - o must be < 0 strictly inside.
            let f0 = nk.dot(&a) - o;
            let slope = nk.dot(&d);
            if f0 >= 0.0 && f0 + slope >= 0.0 {
                // Both ends on or beyond this edge's line: the segment stays out.
                return false;
            }
            if slope.abs() <= flat {
                if f0 >= -tol {
                    return false;
                }
                continue;
            }
            let t = -f0 / slope;
            if slope > 0.0 {
                hi = hi.min(t);
            } else {
                lo = lo.max(t);
            }
            if lo >= hi {
                return false;
            }
        }
        // Inside for t in (lo, hi): it enters only if that stretch is longer than the tolerance
        // and reaches a depth beyond it.
        if (hi - lo) * d.norm() <= tol {
            return false;
        }
        let mid = a + d * (0.5 * (lo + hi));
        self.depth(mid) < -tol
    }

    /// The perimeter.
    pub fn perimeter(&self) -> f64 {
        (0..self.vertices.len())
            .map(|k| {
                let (a, b) = self.edge(k);
                (b - a).norm()
            })
            .sum()
    }

    /// Whether the segment `[a, b]` comes within `within` of the polygon: a quick test on the
    /// disc that holds it and on the polygon with its edge lines moved out by `within` first,
    /// then the distances between the segment's ends and the edges and between the vertices
    /// and the segment (squared, stopping at the first that is near enough), and last whether
    /// the segment crosses the polygon.
    pub fn near(&self, a: Vec2, b: Vec2, within: f64) -> bool {
        if within < 0.0 || self.clear_of_disc(a, b, within) || !self.meets_grown(a, b, within) {
            return false;
        }
        let near_sq = |p: Vec2, s: Vec2, e: Vec2| {
            let d = e - s;
            let t = ((p - s).dot(&d) / d.norm_squared().max(f64::MIN_POSITIVE)).clamp(0.0, 1.0);
            (s + d * t - p).norm_squared() <= within * within
        };
        if self.depth(a) <= 0.0 {
            return true;
        }
        for k in 0..self.vertices.len() {
            let (s, e) = self.edge(k);
            if near_sq(s, a, b) || near_sq(a, s, e) || near_sq(b, s, e) {
                return true;
            }
        }
        self.blocks(a, b)
    }

    /// Whether the segment `[a, b]` meets the polygon with every edge line moved out by
    /// `within` (plus a rounding allowance): a polygon with sharp corners that holds every
    /// point within `within` of this one, so `false` means the segment is farther than that.
    /// A clipping of the segment against the moved half-planes, without square roots.
    fn meets_grown(&self, a: Vec2, b: Vec2, within: f64) -> bool {
        let d = b - a;
        let slack = within + 1e-9 * (1.0 + max_abs(a) + max_abs(b) + within.abs());
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        for (n, o) in self.planes() {
            // g(t) = n . (a + t d) - o - slack <= 0 in the moved half-plane.
            let g0 = n.dot(&a) - o - slack;
            let slope = n.dot(&d);
            if slope == 0.0 {
                if g0 > 0.0 {
                    return false;
                }
                continue;
            }
            let t = -g0 / slope;
            if slope > 0.0 {
                hi = hi.min(t);
            } else {
                lo = lo.max(t);
            }
            if lo > hi {
                return false;
            }
        }
        true
    }

    /// A half-plane `normal . z <= offset` holding the segment `[a, b]` and none of the
    /// polygon's interior (a separating line: one of the polygon's edges or the segment's own
    /// line); `None` when the segment enters the polygon.
    pub fn separating(&self, a: Vec2, b: Vec2) -> Option<(Vec2, f64)> {
        let tol = TOL * (1.0 + max_abs(a) + max_abs(b));
        let m = self.vertices.len();
        let mut best: Option<(f64, Vec2, f64)> = None;
        let mut offer = |gap: f64, n: Vec2, o: f64| {
            if gap >= -tol && best.is_none_or(|(g, _, _)| gap > g) {
                best = Some((gap, n, o));
            }
        };
        for k in 0..m {
            let (n, o) = self.half_plane(k);
            // The polygon is in n . z <= o; the segment beyond it.
            offer(n.dot(&a).min(n.dot(&b)) - o, -n, -o);
        }
        let d = b - a;
        if d.norm() > 0.0 {
            let n = Vec2::new(-d.y, d.x) / d.norm();
            let at = n.dot(&a);
            let (lo, hi) =
                self.vertices.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                    let s = n.dot(v);
                    (l.min(s), h.max(s))
                });
            offer(lo - at, n, at);
            offer(at - hi, -n, -at);
        }
        best.map(|(_, n, o)| (n, o))
    }

    /// Whether the line from `from` through vertex `k` only touches the polygon there (the two
    /// neighbours of `k` lie on one side of it): a tangent, the only way a shortest path meets
    /// a vertex.
    fn tangent_at(&self, k: usize, from: Vec2) -> bool {
        // (The routes' graph asks this of every pair of vertices of two polygons at every
        // placement, so it is written for speed: one look at the vertices, neighbours
        // without a division, and the second neighbour only where the first leaves it open.)
        let vs = &self.vertices[..];
        let n = vs.len();
        let v = vs[k];
        let d = v - from;
        let side = |p: Vec2| d.x * (p.y - v.y) - d.y * (p.x - v.x);
        let tol = TOL * (1.0 + max_abs(d)) * (1.0 + max_abs(v));
        let a = side(vs[if k == 0 { n - 1 } else { k - 1 }]);
        if a >= -tol && a <= tol {
            return true;
        }
        let b = side(vs[if k + 1 == n { 0 } else { k + 1 }]);
        !(a < -tol && b > tol || a > tol && b < -tol)
    }
}

/// Where a route ends: the region to enter, as the shape the shield aims at.
#[derive(Debug, Clone, Copy)]
pub struct Goal {
    /// The entry shape.
    pub shape: Shape,
    /// Its centre.
    pub centre: Vec2,
}

impl Goal {
    /// The nearest point of the shape to `p`, and the signed distance to it.
    pub fn nearest(&self, p: Vec2) -> (Vec2, f64) {
        let sd = self.shape.signed_distance(self.centre, p);
        if sd <= 0.0 {
            return (p, sd);
        }
        let g = self.shape.signed_distance_gradient(self.centre, p);
        (p - g * sd, sd)
    }
}

/// A shortest route: its length and its corners (polygon vertices), then the point of the
/// goal it ends at.
#[derive(Debug, Default, PartialEq)]
pub struct Route {
    /// The geodesic distance `D` (the signed distance to the goal where it is in view).
    pub length: f64,
    /// The corners in order, the last one the end on the goal.
    pub points: SmallVec<[Vec2; 8]>,
}

impl Clone for Route {
    /// One copy of the points (`SmallVec`'s own `clone` pushes them one by one; a step
    /// clones the route it measured for the pieces that follow it).
    fn clone(&self) -> Route {
        Route { length: self.length, points: SmallVec::from_slice(&self.points) }
    }
}

/// The last route computed, by its start and goal.
#[derive(Debug, Default)]
struct Memo {
    /// The start and the goal's centre and shape; `None` before the first route.
    key: Option<(Vec2, Vec2, Shape)>,
    /// Whether a route was found, and it (its storage is reused by the next search).
    found: bool,
    route: Route,
}

/// Every vertex's distance to one goal along the graph (`inf` where none), and the next vertex
/// on the way (`usize::MAX`: straight to the goal). Its storage is kept from one placement of
/// the polygons to the next.
#[derive(Debug, Clone, Default)]
struct ToGoal {
    /// The goal's centre and shape; `None` while nothing is computed for this placement.
    key: Option<(Vec2, Shape)>,
    dist: Vec<f64>,
    next: Vec<usize>,
    /// Dijkstra's settled vertices (scratch).
    done: Vec<bool>,
}

/// The regions to avoid at one time, as octagons.
#[derive(Debug, Default)]
pub struct Zones {
    /// One polygon per region to avoid.
    pub polygons: Vec<Polygon>,
    /// Every polygon's vertices, in order, as (position, polygon, index in it).
    nodes: Vec<(Vec2, usize, usize)>,
    /// The edges between them a shortest route may take (along a polygon's edge, or a
    /// bitangent between two polygons that no polygon blocks), with their lengths.
    graph: Vec<Vec<(usize, f64)>>,
    /// The last route computed: a step asks for the same route several times (the barrier,
    /// then the shield's pieces). A lock, uncontended, so that a shield can be shared.
    memo: std::sync::Mutex<Memo>,
    /// Every vertex's distance to the last goal asked for, kept while neither moves (a route
    /// is then the best tangent from the start plus that distance).
    to_goal: std::sync::Mutex<ToGoal>,
    /// The push radius `r = d_max + w_max` of the measure `M`.
    pub ball: f64,
    /// The extra length of a leg between two events from each region to each other
    /// (row-major by region, `guarantee::leg_detours`, set at every reset); empty when every
    /// leg may need to go around every polygon.
    pub legs: Vec<f64>,
    /// Where the last step's action aimed, carried along by the region to avoid next to it:
    /// a point outside every octagon within `r` of the agent whose `D + |y - x|` the last step
    /// bounded (`docs/exact-shield.md`). `None` at a start or when the agent did not move as the
    /// shield said (then `M` is searched for).
    pub base: Option<Vec2>,
}

impl Clone for Zones {
    fn clone(&self) -> Zones {
        Zones { ball: self.ball, base: self.base, ..Zones::new(self.polygons.clone()) }
    }
}

impl Zones {
    /// The octagons `polygons`, with the measure's push radius `ball`.
    pub fn with_ball(polygons: Vec<Polygon>, ball: f64) -> Zones {
        Zones { ball, ..Zones::new(polygons) }
    }

    /// The octagons `polygons`.
    pub fn new(polygons: Vec<Polygon>) -> Zones {
        let mut zones = Zones { polygons, ..Zones::default() };
        zones.build();
        zones
    }

    /// The vertices and the graph of edges between them.
    fn build(&mut self) {
        self.nodes.clear();
        for (i, poly) in self.polygons.iter().enumerate() {
            self.nodes.extend(poly.vertices.iter().enumerate().map(|(k, &p)| (p, i, k)));
        }
        let n = self.nodes.len();
        // Each vertex's edge list keeps its storage from the last placement (the polygons
        // move at every step when a region to avoid does).
        self.graph.truncate(n);
        for edges in &mut self.graph {
            edges.clear();
        }
        self.graph.resize_with(n, Vec::new);
        // Each pair once, `u < v`, in order, so that every vertex's edge list is sorted by the
        // other end (Dijkstra's ties depend on that order). A polygon's vertices are
        // consecutive nodes: `u` (its `uk`-th of `m`) meets the later ones of its own polygon
        // only along an edge, at `uk + 1` and, for the first vertex, at the last one.
        let mut first = 0;
        for (ui, poly) in self.polygons.iter().enumerate() {
            let m = poly.vertices.len();
            for uk in 0..m {
                let u = first + uk;
                let pu = poly.vertices[uk];
                if uk + 1 < m {
                    Self::link(&mut self.graph, u, u + 1, pu, poly.vertices[uk + 1]);
                }
                if uk == 0 && m > 2 {
                    Self::link(&mut self.graph, u, first + m - 1, pu, poly.vertices[m - 1]);
                }
                let mut v = first + m;
                for other in &self.polygons[ui + 1..] {
                    for (vk, &pv) in other.vertices.iter().enumerate() {
                        if other.tangent_at(vk, pu) && poly.tangent_at(uk, pv) && self.clear(pu, pv)
                        {
                            Self::link(&mut self.graph, u, v, pu, pv);
                        }
                        v += 1;
                    }
                }
            }
            first += m;
        }
    }

    /// Adds the edge between vertices `u < v` (at `pu` and `pv`) to both their lists.
    #[inline]
    fn link(graph: &mut [Vec<(usize, f64)>], u: usize, v: usize, pu: Vec2, pv: Vec2) {
        let cost = (pv - pu).norm();
        graph[u].push((v, cost));
        graph[v].push((u, cost));
    }

    /// The point the first leg is measured from and its route: the base point, or the point
    /// that gives `M(x)`; with `D + |y - x|`.
    pub fn start(&self, x: Vec2, goal: &Goal) -> Option<(f64, Vec2, Route)> {
        if let Some(y) = self.base
            && let Some(route) = self.route(y, goal)
        {
            return Some((route.length + (y - x).norm(), y, route));
        }
        self.measure(x, self.ball, goal)
    }

    /// [`start`](Self::start) without a copy of the route: `D(y) + |y - x|`, `y` and `D(y)`.
    pub fn start_point(&self, x: Vec2, goal: &Goal) -> Option<(f64, Vec2, f64)> {
        if let Some(y) = self.base
            && let Some(length) = self.route_length(y, goal)
        {
            return Some((length + (y - x).norm(), y, length));
        }
        self.measure(x, self.ball, goal).map(|(m, y, route)| (m, y, route.length))
    }

    /// The first leg's measure from `x` (`+inf` without a route).
    pub fn first_leg(&self, x: Vec2, goal: &Goal) -> f64 {
        self.start_point(x, goal).map_or(f64::INFINITY, |(m, _, _)| m)
    }

    /// After the polygons moved: rebuilds the graph and forgets the last route.
    pub fn moved(&mut self) {
        self.build();
        let memo = self.memo.get_mut().unwrap_or_else(std::sync::PoisonError::into_inner);
        memo.key = None;
        self.to_goal.get_mut().unwrap_or_else(std::sync::PoisonError::into_inner).key = None;
    }

    /// Every vertex's distance to `goal` along the graph: a Dijkstra from the goal, the
    /// vertices that see their nearest point of it first.
    fn distances_to(&self, goal: &Goal, out: &mut ToGoal) {
        let n = self.nodes.len();
        let ToGoal { key, dist, next, done } = out;
        *key = Some((goal.centre, goal.shape));
        dist.clear();
        dist.resize(n, f64::INFINITY);
        next.clear();
        next.resize(n, usize::MAX);
        done.clear();
        done.resize(n, false);
        for (k, &(p, _, _)) in self.nodes.iter().enumerate() {
            let (q, sd) = goal.nearest(p);
            if self.clear(p, q) {
                dist[k] = sd;
            }
        }
        while let Some(u) = (0..n)
            .filter(|&i| !done[i] && dist[i].is_finite())
            .min_by(|&a, &b| dist[a].total_cmp(&dist[b]))
        {
            done[u] = true;
            for &(v, cost) in &self.graph[u] {
                if !done[v] && dist[u] + cost < dist[v] {
                    dist[v] = dist[u] + cost;
                    next[v] = u;
                }
            }
        }
    }

    /// Whether `[a, b]` stays out of every polygon's interior.
    pub fn clear(&self, a: Vec2, b: Vec2) -> bool {
        self.polygons.iter().all(|p| !p.blocks(a, b))
    }

    /// Whether `p` is outside every polygon, up to `tol`.
    pub fn outside(&self, p: Vec2, tol: f64) -> bool {
        self.polygons.iter().all(|q| q.holds_outside(p, tol))
    }

    /// The shortest route from `from` (outside every polygon) to `goal`; `None` when there is
    /// none (the goal is walled in).
    pub fn route(&self, from: Vec2, goal: &Goal) -> Option<Route> {
        self.with_route(from, goal, |route| route.cloned())
    }

    /// The length of [`route`](Self::route).
    pub fn route_length(&self, from: Vec2, goal: &Goal) -> Option<f64> {
        self.with_route(from, goal, |route| route.map(|r| r.length))
    }

    /// `f` of the route from `from` to `goal`, searched for unless it is the last one asked
    /// for. `f` must not ask the zones for another route (the memo is locked meanwhile).
    fn with_route<T>(&self, from: Vec2, goal: &Goal, f: impl FnOnce(Option<&Route>) -> T) -> T {
        let mut memo = self.memo.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let memo = &mut *memo;
        if memo.key != Some((from, goal.centre, goal.shape)) {
            memo.found = self.search(from, goal, &mut memo.route);
            memo.key = Some((from, goal.centre, goal.shape));
        }
        f(memo.found.then_some(&memo.route))
    }

    /// [`route`](Self::route), computed into `out`; `false` when there is none.
    fn search(&self, from: Vec2, goal: &Goal, out: &mut Route) -> bool {
        out.points.clear();
        let (p, sd) = goal.nearest(from);
        if self.clear(from, p) {
            out.points.push(p);
            out.length = sd;
            return true;
        }
        // The best tangent from the start to a vertex it sees, plus that vertex's distance to
        // the goal along the graph (computed once per goal and polygon placement).
        let mut cache = self.to_goal.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if cache.key != Some((goal.centre, goal.shape)) {
            self.distances_to(goal, &mut cache);
        }
        let to_goal = &*cache;
        let mut best: Option<(f64, usize)> = None;
        for (k, &(pv, vi, vk)) in self.nodes.iter().enumerate() {
            let total = (pv - from).norm() + to_goal.dist[k];
            if best.is_none_or(|(b, _)| total < b)
                && self.polygons[vi].tangent_at(vk, from)
                && self.clear(from, pv)
            {
                best = Some((total, k));
            }
        }
        let Some((length, first)) = best else { return false };
        let mut at = first;
        while at != usize::MAX {
            out.points.push(self.nodes[at].0);
            at = to_goal.next[at];
        }
        let last = out.points.last().copied().unwrap_or(from);
        let (end, _) = goal.nearest(last);
        out.points.push(end);
        out.length = length;
        true
    }

    /// `M(x)`: the least `D(y) + |y - x|` over finitely many points `y` outside every polygon
    /// within `r` of `x`, with that `y` and its route; `None` when no such point has a route.
    ///
    /// The candidates are `x`, the vertices within `r`, the points where the circle of radius
    /// `r` crosses an edge, the nearest boundary point, and the points `r` from `x` toward each
    /// vertex. They need not include the minimiser over all such `y` (for example where the
    /// segment from `x` to the goal's nearest point leaves a polygon), so the result is an
    /// upper bound on it.
    pub fn measure(&self, x: Vec2, r: f64, goal: &Goal) -> Option<(f64, Vec2, Route)> {
        let tol = TOL * (1.0 + max_abs(x));
        let near: SmallVec<[&Polygon; 4]> =
            self.polygons.iter().filter(|p| p.signed_distance(x) < r + tol).collect();
        if near.is_empty() {
            return self.route(x, goal).map(|route| (route.length, x, route));
        }
        let mut candidates: SmallVec<[Vec2; 32]> = SmallVec::new();
        candidates.push(x);
        for poly in &near {
            candidates.push(poly.nearest_boundary(x));
            let m = poly.vertices.len();
            for k in 0..m {
                let v = poly.vertices[k];
                let d = v - x;
                if d.norm() <= r {
                    candidates.push(v);
                } else {
                    candidates.push(x + d * (r / d.norm()));
                }
                // The circle |y - x| = r against edge k.
                let (a, b) = poly.edge(k);
                let e = b - a;
                let ee = e.norm_squared();
                let foot = a + e * ((x - a).dot(&e) / ee);
                let h2 = r * r - (foot - x).norm_squared();
                if h2 >= 0.0 {
                    let h = h2.sqrt() / ee.sqrt();
                    for s in [h, -h] {
                        let q = foot + e * s;
                        if (q - a).dot(&e) >= 0.0 && (q - b).dot(&e) <= 0.0 {
                            candidates.push(q);
                        }
                    }
                }
            }
        }
        let mut best: Option<(f64, Vec2, Route)> = None;
        for y in candidates {
            let off = (y - x).norm();
            if off > r + tol || !self.outside(y, tol) {
                continue;
            }
            if let Some(route) = self.route(y, goal) {
                let m = route.length + off;
                if best.as_ref().is_none_or(|(b, _, _)| m < *b) {
                    best = Some((m, y, route));
                }
            }
        }
        best
    }
}

/// The point a step takes along `route` from `start`: the first point of the route at distance
/// `step` from `start` (the route is at least as long up to there), or, when all of it lies
/// nearer, its end pushed on into the goal by the rest of the step.
pub fn witness(start: Vec2, route: &Route, step: f64, goal: &Goal) -> Vec2 {
    let mut a = start;
    for &b in &route.points {
        if (b - start).norm() >= step {
            // Solve |a + s (b - a) - start| = step for s in [0, 1].
            let d = b - a;
            let w = a - start;
            let (qa, qb, qc) = (d.norm_squared(), 2.0 * w.dot(&d), w.norm_squared() - step * step);
            let disc = (qb * qb - 4.0 * qa * qc).max(0.0);
            let s = ((-qb + disc.sqrt()) / (2.0 * qa)).clamp(0.0, 1.0);
            return a + d * s;
        }
        a = b;
    }
    // The end is within the step: go on into the goal.
    let rest = step - (a - start).norm();
    let inward = -goal.shape.signed_distance_gradient(goal.centre, a);
    a + inward * rest.max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> Vec2 {
        Vec2::new(x, y)
    }

    #[test]
    fn octagons_hold_what_they_are_built_around() {
        let disc = Polygon::around(&Shape::Disc { radius: 1.0 }, v(2.0, 3.0), 0.5);
        assert_eq!(disc.vertices.len(), 8);
        // Inradius 1.5 in every direction of a normal, circumradius 1.5 / cos(22.5°).
        assert!((disc.signed_distance(v(3.5, 3.0))).abs() < 1e-12);
        for k in 0..64 {
            let a = k as f64 * std::f64::consts::TAU / 64.0;
            assert!(disc.signed_distance(v(2.0, 3.0) + v(a.cos(), a.sin()) * 1.5) <= 1e-12);
        }
        let boxed = Polygon::around(&Shape::Box { half: v(1.0, 0.5) }, Vec2::zeros(), 0.0);
        assert_eq!(boxed.vertices.len(), 4, "{boxed:?}");
        let rounded = Polygon::around(&Shape::Box { half: v(1.0, 0.5) }, Vec2::zeros(), 0.2);
        assert_eq!(rounded.vertices.len(), 8);
        assert!(rounded.signed_distance(v(1.2, 0.0)).abs() < 1e-12);
    }

    /// The graph as the plain definition has it: every pair `u < v` in order, along an edge of
    /// one polygon, or a bitangent between two that no polygon blocks.
    fn graph_by_definition(zones: &Zones) -> Vec<Vec<(usize, f64)>> {
        let n = zones.nodes.len();
        let mut graph = vec![Vec::new(); n];
        for u in 0..n {
            let (pu, ui, uk) = zones.nodes[u];
            for v in u + 1..n {
                let (pv, vi, vk) = zones.nodes[v];
                let ok = if ui == vi {
                    let m = zones.polygons[ui].vertices.len();
                    (uk + 1) % m == vk || (vk + 1) % m == uk
                } else {
                    zones.polygons[vi].tangent_at(vk, pu)
                        && zones.polygons[ui].tangent_at(uk, pv)
                        && zones.clear(pu, pv)
                };
                if ok {
                    let cost = (pv - pu).norm();
                    graph[u].push((v, cost));
                    graph[v].push((u, cost));
                }
            }
        }
        graph
    }

    /// Octagons and boxes of four corners, moved again and again in place with their graph
    /// rebuilt over the last one's storage: the graph is the definition's to the bit, and the
    /// polygons and the routes are those of zones built afresh at the same places.
    #[test]
    fn the_graph_rebuilt_in_place_is_the_definitions() {
        let shapes = [
            (Shape::Disc { radius: 0.6 }, 0.1),
            (Shape::Box { half: v(0.8, 0.3) }, 0.0),
            (Shape::Box { half: v(0.4, 0.5) }, 0.15),
            (Shape::Disc { radius: 0.3 }, 0.0),
        ];
        let origin: Vec<Polygon> = shapes
            .iter()
            .map(|(shape, grow)| Polygon::around(shape, Vec2::zeros(), *grow))
            .collect();
        let mut zones = Zones::new(origin.clone());
        let goal = Goal { shape: Shape::Disc { radius: 0.5 }, centre: v(9.0, 1.0) };
        let mut seed = 0x2545_F491_4F6C_DD1Du64;
        let mut draw = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut edges = 0;
        for _ in 0..200 {
            let places: Vec<Vec2> =
                (0..origin.len()).map(|_| v(8.0 * draw(), 6.0 * draw())).collect();
            for ((poly, o), &c) in zones.polygons.iter_mut().zip(&origin).zip(&places) {
                poly.translate_from(o, c);
            }
            zones.moved();
            let fresh =
                Zones::new(origin.iter().zip(&places).map(|(o, &c)| o.translated(c)).collect());
            assert_eq!(zones.polygons, fresh.polygons);
            assert_eq!(zones.graph, graph_by_definition(&zones));
            assert_eq!(zones.graph, fresh.graph);
            edges += zones.graph.iter().map(Vec::len).sum::<usize>();
            let from = v(-1.0, 3.0 + draw());
            assert_eq!(zones.route(from, &goal), fresh.route(from, &goal));
        }
        // Bitangents as well as the polygons' own edges (8 + 4 + 8 + 8 of them, two ends each).
        assert!(edges > 200 * 56, "{edges} edge ends");
    }

    #[test]
    fn blocking_and_routes_around_one_octagon() {
        let zones =
            Zones::new(vec![Polygon::around(&Shape::Disc { radius: 1.0 }, Vec2::zeros(), 0.0)]);
        assert!(zones.polygons[0].blocks(v(-3.0, 0.0), v(3.0, 0.0)));
        // Along an edge, or through a vertex only: not blocked.
        let p = &zones.polygons[0];
        assert!(!p.blocks(p.vertices[0], p.vertices[1]));
        assert!(!p.blocks(v(-3.0, 2.0), v(3.0, 2.0)));
        let goal = Goal { shape: Shape::Disc { radius: 0.2 }, centre: v(4.0, 0.0) };
        let straight = zones.route(v(4.0, 2.0), &goal).unwrap();
        assert!((straight.length - 1.8).abs() < 1e-12);
        let around = zones.route(v(-4.0, 0.0), &goal).unwrap();
        // Longer than straight through, no longer than around the circumscribed square.
        assert!(around.length > 8.0 - 0.2 && around.length < 8.0 + 2.0, "{around:?}");
        // Every leg clears the octagon, and the legs add up to the length.
        let mut a = v(-4.0, 0.0);
        let mut total = 0.0;
        for &b in &around.points {
            assert!(zones.clear(a, b), "{a:?} -> {b:?}");
            total += (b - a).norm();
            a = b;
        }
        assert!((total - around.length).abs() < 1e-9);
    }

    #[test]
    fn the_measure_credits_an_undoable_push() {
        let zones =
            Zones::new(vec![Polygon::around(&Shape::Disc { radius: 1.0 }, Vec2::zeros(), 0.0)]);
        let goal = Goal { shape: Shape::Disc { radius: 0.2 }, centre: v(0.0, 4.0) };
        // Just inside the octagon's top edge: M is the route from the edge plus the push.
        let x = v(0.0, 0.95);
        let (m, y, _) = zones.measure(x, 0.1, &goal).unwrap();
        assert!((y - v(0.0, 1.0)).norm() < 1e-9 && (m - (0.05 + 2.8)).abs() < 1e-9, "{m} {y:?}");
        // Far from it, M = D.
        let (m, y, route) = zones.measure(v(3.0, 4.0), 0.1, &goal).unwrap();
        assert_eq!(y, v(3.0, 4.0));
        assert!((m - route.length).abs() < 1e-15);
    }

    #[test]
    fn the_witness_advances_the_route_by_a_step() {
        let zones =
            Zones::new(vec![Polygon::around(&Shape::Disc { radius: 1.0 }, Vec2::zeros(), 0.0)]);
        let goal = Goal { shape: Shape::Disc { radius: 0.2 }, centre: v(4.0, 0.0) };
        let start = v(-4.0, 0.3);
        let route = zones.route(start, &goal).unwrap();
        for step in [0.05, 0.2, 0.7] {
            let z = witness(start, &route, step, &goal);
            assert!(((z - start).norm() - step).abs() < 1e-9);
            assert!(zones.outside(z, 1e-12));
            let after = zones.route(z, &goal).unwrap();
            assert!(
                after.length <= route.length - step + 1e-9,
                "{step}: {} vs {}",
                after.length,
                route.length
            );
        }
    }
}
