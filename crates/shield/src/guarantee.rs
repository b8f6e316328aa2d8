//! What the exact shield proves for a specification, and what it cannot
//! (`docs/exact-shield.md`, "The claim" and "What is refused").
//!
//! The claim of [`Mode::Exact`](crate::Mode::Exact): from a start the shield accepts, no
//! episode violates the task, for every learner, every disturbance and every region motion
//! within the bounds. The proof (in the document) holds under conditions on the specification
//! and its regions; [`static_limitations`] and [`motion_limitations`] list the conditions a
//! specification breaks, each as a [`Limitation`] naming its regions. A shield asked for a
//! [`Guarantee::Proven`] run refuses such a specification; one asked for
//! [`Guarantee::BestEffort`] runs it and reports the limitations.

use std::fmt;
use std::str::FromStr;

use crate::envelope::circumradius;
use crate::geometry::{Shape, Short, Vec2, sup_signed_distance};
use crate::plan::World;
use crate::search::KeepWindow;
use crate::shield::Config;
use crate::task::{Region, Task, TaskKind};

/// What a run asks of the exact shield.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Guarantee {
    /// Only specifications the proof covers; the others are refused with the reasons.
    #[default]
    Proven,
    /// Any specification the shield can compile, enforced as well as it can; the limitations
    /// are reported instead of refused.
    BestEffort,
}

impl Guarantee {
    /// Every guarantee, in the order of its names.
    pub const ALL: [Guarantee; 2] = [Guarantee::Proven, Guarantee::BestEffort];

    /// Its name in scenario files, the CLI and Python.
    pub fn name(self) -> &'static str {
        match self {
            Guarantee::Proven => "proven",
            Guarantee::BestEffort => "best-effort",
        }
    }
}

/// What a run proves, as every report names it: `"proven"` for the exact shield when every
/// condition of its proof holds, `"best-effort"` when some does not (`limitations`), and
/// `"none"` for the CBF-QP and no shield, which prove nothing in discrete time.
pub fn reported(mode: crate::shield::Mode, limitations: &[Limitation]) -> &'static str {
    match mode {
        crate::shield::Mode::Exact if limitations.is_empty() => "proven",
        crate::shield::Mode::Exact => "best-effort",
        _ => "none",
    }
}

impl fmt::Display for Guarantee {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Guarantee {
    type Err = String;

    fn from_str(s: &str) -> Result<Guarantee, String> {
        Guarantee::ALL
            .into_iter()
            .find(|g| g.name() == s)
            .ok_or_else(|| format!("unknown guarantee '{s}' (expected 'proven' or 'best-effort')"))
    }
}

/// A condition of the proof that a specification breaks.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Limitation {
    /// The regions it concerns, by name.
    pub regions: Vec<String>,
    /// What is wrong, naming them.
    pub reason: String,
}

impl fmt::Display for Limitation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.reason)
    }
}

/// How far the disturbance and a region's own move can shift the agent relative to the region
/// in one step, with the shield's margin: `d_max + v_R + margin`.
pub fn clearance(config: &Config, region: &Region) -> f64 {
    config.d_max + region.v_max + config.margin
}

/// The part of `region` the shield aims at: a disc itself; a box shrunk by its clearance `rho`
/// and grown back by `rho` with round corners. Moving straight at full speed toward the nearest
/// point of that shape lowers the distance to it at full speed until the agent is inside it,
/// and from there the box shrunk by `rho` (where a step surely stays in the box) is at most
/// `rho` away; toward a box's own corner, the depth inside would grow more slowly than the
/// step. A box too small for it keeps its shape (a limitation says so).
pub fn entry_shape(config: &Config, region: &Region) -> Shape {
    match region.shape {
        Shape::Box { half } => {
            let rho = clearance(config, region);
            let core = half.add_scalar(-rho);
            if rho > 0.0 && core.x >= 0.0 && core.y >= 0.0 {
                Shape::Rounded { half: core, radius: rho }
            } else {
                region.shape
            }
        }
        shape => shape,
    }
}

/// The worst-case closing speed `kappa` of the exact shield's chain: `u_max - d_max - 2 margin`
/// (the margin twice: every step of the proof's witness then has `margin` to spare against
/// rounding, `docs/exact-shield.md`, "Numerics"), less
/// `d_max + v_K + 2 margin` for the fastest region an until keeps (the agent may have to undo
/// the disturbance's push out of it before it closes in), and less `2 w_max + 2 W` for the
/// regions to avoid in a specification with visits (`w_max` the fastest of them, `W` the sum of
/// their speeds: how much more a route around them may grow in a step). With both, both are
/// subtracted (`docs/exact-shield.md`).
pub fn closing_speed(tasks: &[Task], regions: &[Region], config: &Config) -> f64 {
    let keep = tasks
        .iter()
        .filter_map(|t| match t.kind {
            TaskKind::Until { keep, .. } => {
                Some(config.d_max + regions[keep].v_max + 2.0 * config.margin)
            }
            _ => None,
        })
        .fold(0.0, f64::max);
    config.u_max - config.d_max - 2.0 * config.margin - keep - avoid_slack(tasks, regions)
}

/// What reduces the closing speed below `u_max - d_max`, for a refusal's message.
fn closing_cause(tasks: &[Task], regions: &[Region]) -> &'static str {
    let until = tasks.iter().any(|t| matches!(t.kind, TaskKind::Until { .. }));
    match (until, avoid_slack(tasks, regions) > 0.0) {
        (true, true) => {
            "while keeping a region for an until and going around moving regions to avoid"
        }
        (true, false) => "while keeping a region for an until",
        (false, true) => "while going around moving regions to avoid",
        (false, false) => "with twice the margin against rounding taken off",
    }
}

/// `2 w_max + 2 W` for the regions to avoid in a specification with visits (0 without).
fn avoid_slack(tasks: &[Task], regions: &[Region]) -> f64 {
    let has_visits =
        tasks.iter().any(|t| !matches!(t.kind, TaskKind::Invariant { inside: false, .. }));
    if !has_visits {
        return 0.0;
    }
    let mut avoided: Vec<usize> = avoided(tasks).into_iter().map(|(r, _, _)| r).collect();
    avoided.sort_unstable();
    avoided.dedup();
    let speeds = avoided.iter().map(|&r| regions[r].v_max);
    2.0 * speeds.clone().fold(0.0f64, f64::max) + 2.0 * speeds.sum::<f64>()
}

/// How far the octagon around `shape` grown by `g` (`route::Polygon::around`) reaches past
/// the region: the largest signed distance of its vertices. For a box it is `g / cos 22.5°`;
/// a disc's octagon reaches further, `(R + g) / cos 22.5° - R`.
pub fn octagon_reach(shape: &Shape, g: f64) -> f64 {
    let octagon = crate::route::Polygon::around(shape, Vec2::zeros(), g);
    octagon.vertices.iter().map(|&v| shape.signed_distance(Vec2::zeros(), v)).fold(g, f64::max)
}

/// The regions to avoid in a specification that also visits regions, with the constants of
/// the proof (`docs/exact-shield.md`, "Regions to avoid with visits"); `None` without either.
pub(crate) fn avoidance(
    tasks: &[Task],
    regions: &[Region],
    config: &Config,
) -> Option<crate::shield::Avoidance> {
    let has_visits =
        tasks.iter().any(|t| !matches!(t.kind, TaskKind::Invariant { inside: false, .. }));
    let mut avoided: Vec<usize> = avoided(tasks).into_iter().map(|(r, _, _)| r).collect();
    avoided.sort_unstable();
    avoided.dedup();
    if !has_visits || avoided.is_empty() {
        return None;
    }
    let w_max = avoided.iter().map(|&r| regions[r].v_max).fold(0.0f64, f64::max);
    let origin: Vec<crate::route::Polygon> = avoided
        .iter()
        .map(|&r| {
            let g = clearance(config, &regions[r]);
            crate::route::Polygon::around(&regions[r].shape, Vec2::zeros(), g)
        })
        .collect();
    // The agent may be off the aimed point by the disturbance, the octagon's move and the
    // rounding of the world's step, which the margin covers.
    let ball = config.d_max + w_max + config.margin;
    let zones = crate::route::Zones::with_ball(origin.clone(), ball);
    Some(crate::shield::Avoidance {
        regions: avoided,
        detour: detour(&zones),
        origin,
        zones,
        ball,
        slack: avoid_slack(tasks, regions),
        w_max,
        aimed: None,
        placed: Vec::new(),
    })
}

/// The extra length of each leg between two events around the octagons, row-major by region
/// (`docs/exact-shield.md`, "Regions to avoid with visits"): half the perimeter of each octagon
/// that may meet the leg. A leg from region `i` to region `j` goes straight from a point of
/// one to a point of the other, so within the hull of the sets their centres can be in over
/// the next `span` steps (their envelopes, else the discs their speeds reach), grown by the
/// farther of their circumradii; an octagon whose own set (its region's envelope or reach,
/// grown by the octagon's circumradius) stays clear of that never meets it. Positions and
/// lengths in one frame; `tol` the distance a centre may lie outside its envelope.
pub(crate) fn leg_detours(
    regions: &[Region],
    centres: &[Vec2],
    span: f64,
    avoided: &[usize],
    octagons: &[crate::route::Polygon],
    tol: f64,
) -> Vec<f64> {
    // Each region's centres as the hull of some points grown by a radius.
    let set = |r: usize, grow: f64| -> (Vec<Vec2>, f64) {
        let region = &regions[r];
        match &region.envelope {
            Some(e) => (e.vertices().to_vec(), grow + tol),
            None => (vec![centres[r]], grow + region.v_max * span),
        }
    };
    let blobs: Vec<(Vec<Vec2>, f64)> =
        (0..regions.len()).map(|r| set(r, circumradius(&regions[r].shape))).collect();
    let zones: Vec<((Vec<Vec2>, f64), f64)> = avoided
        .iter()
        .zip(octagons)
        .map(|(&a, o)| {
            let reach = o.vertices.iter().map(|v| v.norm()).fold(0.0, f64::max);
            (set(a, reach), 0.5 * o.perimeter())
        })
        .collect();
    let n = regions.len();
    let mut out = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            let (pi, ri) = &blobs[i];
            let (pj, rj) = &blobs[j];
            let leg = crate::envelope::hull(&[&pi[..], &pj[..]].concat());
            let r = ri.max(*rj);
            out[i * n + j] = zones
                .iter()
                .filter(|((pa, ra), _)| leg.distance(&crate::envelope::hull(pa)) <= r + ra + tol)
                .map(|(_, half)| half)
                .sum();
        }
    }
    out
}

/// The extra length a leg between two events may need to go around the octagons: half of each
/// one's perimeter (a straight leg crosses a convex octagon at most once, and the shorter way
/// around it along its boundary is at most half its perimeter).
pub fn detour(zones: &crate::route::Zones) -> f64 {
    zones.polygons.iter().map(|p| 0.5 * p.perimeter()).sum()
}

/// Whether `region` surely lies inside the region `keep.region` keeps, shrunk by its
/// clearance, at every step from `t` to the keep's end (worst case of both motions).
pub fn inside_keep(world: &World<'_>, region: usize, keep: &KeepWindow, t: i64) -> bool {
    let (p, k) = (&world.regions[region], &world.regions[keep.region]);
    let span = (keep.until - t).max(0) as f64;
    let (cp, ck) = (world.centres[region], world.centres[keep.region]);
    worst_depth(p, cp, k, ck, span, keep.tol) <= -keep.rho
}

/// An upper bound, over the next `span` steps, on how far the farthest point of region `p`
/// lies outside region `k` (`sup_{y in P} sd_K(y)`, negative when `P` lies inside `K` with
/// room to spare), from their centres `cp` and `ck` now (`docs/exact-shield.md`, "Motion
/// envelopes"). Each centre stays within its speed's reach and, if it has one, in its
/// envelope (given within `tol` of it); `sup sd` is 1-Lipschitz in each centre and convex in
/// their difference (`K` convex), so over an envelope it is largest at a vertex. The least
/// of the bounds that apply holds.
pub(crate) fn worst_depth(p: &Region, cp: Vec2, k: &Region, ck: Vec2, span: f64, tol: f64) -> f64 {
    depth_bounds(p, cp, k, ck, tol)
        .map(|(a, b)| a + b * span)
        .into_iter()
        .fold(f64::INFINITY, f64::min)
}

/// The bounds of [`worst_depth`] as `(value now, growth per step)`: by speed, and by envelope
/// (growing only by the speed of a centre without one; `+inf` now when neither has one).
fn depth_bounds(p: &Region, cp: Vec2, k: &Region, ck: Vec2, tol: f64) -> [(f64, f64); 2] {
    let sup = |a: Vec2, b: Vec2| sup_signed_distance(&p.shape, a, &k.shape, b);
    let reach = (sup(cp, ck), p.v_max + k.v_max);
    let worst = |ps: &[Vec2], ks: &[Vec2]| {
        ps.iter()
            .flat_map(|&a| ks.iter().map(move |&b| sup(a, b)))
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let bound = match (&p.envelope, &k.envelope) {
        (None, None) => (f64::INFINITY, 0.0),
        (Some(ep), None) => (worst(&ep.vertices(), &[ck]) + tol, k.v_max),
        (None, Some(ek)) => (worst(&[cp], &ek.vertices()) + tol, p.v_max),
        (Some(ep), Some(ek)) => (worst(&ep.vertices(), &ek.vertices()) + 2.0 * tol, 0.0),
    };
    [reach, bound]
}

/// How many more steps each of `targets` surely lies inside region `keep` shrunk by `rho`
/// ([`worst_depth`] at most `-rho`), from the centres now: the largest whole number for
/// which every target's bound holds, `-1` when one does not hold now, `i64::MAX` when none
/// can ever break it (`docs/exact-shield.md`, "Untils").
pub(crate) fn until_room(
    regions: &[Region],
    centres: &[Vec2],
    keep: usize,
    targets: &[usize],
    rho: f64,
    tol: f64,
) -> i64 {
    let k = &regions[keep];
    let mut room = i64::MAX;
    for &p in targets {
        let bounds = depth_bounds(&regions[p], centres[p], k, centres[keep], tol);
        // The longest span each bound holds for; the target is inside while either does.
        let longest = bounds
            .iter()
            .map(|&(a, b)| {
                // NaN holds nothing.
                if a.is_nan() || a > -rho {
                    -1
                } else if b <= 0.0 {
                    i64::MAX
                } else {
                    let mut s = ((-rho - a) / b).floor().min(1e15) as i64;
                    // The division rounds: step back to where the bound holds as computed.
                    while s >= 0 && a + b * s as f64 > -rho {
                        s -= 1;
                    }
                    s
                }
            })
            .max()
            .unwrap_or(-1);
        room = room.min(longest);
    }
    room
}

/// A lower bound on the distance between regions `a` and `b` at every step of the next `span`,
/// from their centres `ca` and `cb` now (`docs/exact-shield.md`, "Motion envelopes"): by their
/// speeds, and where they have envelopes (centres given within `tol` of them) by the distance
/// between the sets their centres stay in, less how far each shape reaches from its centre.
/// Both bounds hold, so the larger does.
pub(crate) fn worst_gap(a: &Region, ca: Vec2, b: &Region, cb: Vec2, span: f64, tol: f64) -> f64 {
    let reach = gap(&a.shape, ca, &b.shape, cb) - (a.v_max + b.v_max) * span;
    let centres = match (&a.envelope, &b.envelope) {
        (None, None) => return reach,
        (Some(ea), None) => ea.distance_to_point(cb) - b.v_max * span - tol,
        (None, Some(eb)) => eb.distance_to_point(ca) - a.v_max * span - tol,
        (Some(ea), Some(eb)) => (ea.distance(eb) - 2.0 * tol)
            .max(ea.distance_to_point(cb) - b.v_max * span - tol)
            .max(eb.distance_to_point(ca) - a.v_max * span - tol),
    };
    reach.max(centres - circumradius(&a.shape) - circumradius(&b.shape))
}

/// The regions the agent must enter or stay in: every visit's alternatives, an until's left
/// side, a region kept with `G[a,b] R`.
fn visited(tasks: &[Task]) -> Vec<usize> {
    let mut out: Vec<usize> = Vec::new();
    for task in tasks {
        let extra: Vec<usize> = match &task.kind {
            TaskKind::Reach { regions, .. } | TaskKind::Periodic { regions, .. } => regions.clone(),
            TaskKind::Until { keep, regions, .. } => {
                std::iter::once(*keep).chain(regions.iter().copied()).collect()
            }
            TaskKind::Invariant { region, inside: true, .. } => vec![*region],
            TaskKind::Invariant { inside: false, .. } => Vec::new(),
        };
        for r in extra {
            if !out.contains(&r) {
                out.push(r);
            }
        }
    }
    out
}

/// The regions to stay out of, with the time window.
fn avoided(tasks: &[Task]) -> Vec<(usize, i64, i64)> {
    tasks
        .iter()
        .filter_map(|t| match t.kind {
            TaskKind::Invariant { region, inside: false, from, to } => Some((region, from, to)),
            _ => None,
        })
        .collect()
}

/// The conditions that do not depend on where the regions are: sizes against the clearance,
/// boxes that could not be held from a corner, regions to visit or keep no slower than the
/// reduced closing speed ([`closing_speed`]).
pub fn static_limitations(tasks: &[Task], regions: &[Region], config: &Config) -> Vec<Limitation> {
    let mut out = Vec::new();
    for r in visited(tasks) {
        let region = &regions[r];
        let rho = clearance(config, region);
        let inner = region.shape.inner_radius();
        if inner <= rho {
            out.push(Limitation {
                regions: vec![region.name.clone()],
                reason: format!(
                    "region '{}' is too small to be entered and held against the disturbance \
                     and its own motion: its inner radius {inner} m must exceed \
                     d_max + v_max = {} m",
                    region.name,
                    Short(rho)
                ),
            });
        } else if let Shape::Box { .. } = region.shape
            && std::f64::consts::SQRT_2 * rho > config.u_max
        {
            out.push(Limitation {
                regions: vec![region.name.clone()],
                reason: format!(
                    "box '{}' can be entered at a corner, from where getting back to the part \
                     of it that can be held takes sqrt(2) (d_max + v_max) = {} m, more than \
                     u_max = {} m in one step",
                    region.name,
                    Short(std::f64::consts::SQRT_2 * rho),
                    config.u_max
                ),
            });
        }
    }
    let closing = closing_speed(tasks, regions, config);
    if closing < config.u_max - config.d_max {
        for r in visited(tasks) {
            let region = &regions[r];
            if region.v_max >= closing {
                out.push(Limitation {
                    regions: vec![region.name.clone()],
                    reason: format!(
                        "region '{}' moves at up to {} m/step, but {} the agent closes in at \
                         only {short_closing} m/step",
                        region.name,
                        region.v_max,
                        closing_cause(tasks, regions),
                        short_closing = Short(closing)
                    ),
                });
            }
        }
    }
    out
}

/// A lower bound on the distance between two regions (0 when they may overlap).
fn gap(a: &Shape, ca: Vec2, b: &Shape, cb: Vec2) -> f64 {
    // Each shape as a box (half 0 for a disc) grown by a radius.
    let parts = |s: &Shape| match *s {
        Shape::Disc { radius } => (Vec2::zeros(), radius),
        Shape::Box { half } => (half, 0.0),
        Shape::Rounded { half, radius } => (half, radius),
    };
    let ((ha, ra), (hb, rb)) = (parts(a), parts(b));
    // The distance between the two boxes is at least their separation along either axis, and
    // exactly the distance between their centres where both are points.
    let d = (ca - cb).abs() - ha - hb;
    let boxes = if ha == Vec2::zeros() && hb == Vec2::zeros() {
        (ca - cb).norm()
    } else if ha == Vec2::zeros() {
        b.signed_distance(cb, ca) + rb
    } else if hb == Vec2::zeros() {
        a.signed_distance(ca, cb) + ra
    } else {
        d.x.max(d.y)
    };
    (boxes - ra - rb).max(0.0)
}

/// The conditions that depend on where the regions start (`centres`, at time `t`): an until
/// with an alternative of its target that could leave the region to keep before its deadline,
/// two untils whose regions to keep could part, regions to avoid that could close in on the
/// agent together (whatever their windows: the shield keeps them out from the start), and in a
/// specification with visits the room around regions to avoid and a region both avoided and
/// visited (`route_limitations`).
pub fn motion_limitations(
    tasks: &[Task],
    regions: &[Region],
    config: &Config,
    centres: &[Vec2],
    t: i64,
) -> Vec<Limitation> {
    let mut out = Vec::new();
    let untils: Vec<(usize, &Vec<usize>, i64, i64)> = tasks
        .iter()
        .filter_map(|task| match &task.kind {
            TaskKind::Until { keep, regions, release, deadline } => {
                Some((*keep, regions, *release, *deadline))
            }
            _ => None,
        })
        .collect();
    for &(keep, targets, release, _) in &untils {
        let k = &regions[keep];
        let rho = clearance(config, k);
        // Each alternative must stay inside until the until's window opens; the shield then
        // plans the visit before any may leave (`until_room`, `Shield::tighten_untils`).
        // Every alternative: the agent may enter any of them, and the shield then waits or
        // holds there.
        let need = (release - t).max(0);
        let inside =
            |p: usize| until_room(regions, centres, keep, &[p], rho, config.margin) >= need;
        if !targets.iter().all(|&p| inside(p)) {
            let names: Vec<String> =
                targets.iter().filter(|&&p| !inside(p)).map(|&p| regions[p].name.clone()).collect();
            out.push(Limitation {
                reason: format!(
                    "until: {} may not lie inside '{}' shrunk by d_max + v_max = {short_rho} m \
                     up to t = {opens}, when the until's window opens (worst case of both \
                     motions from their starts, and of their envelopes), so a visit there could \
                     need leaving '{}' (every alternative of an until's target must stay inside \
                     what it keeps until it is visited)",
                    names.iter().map(|n| format!("'{n}'")).collect::<Vec<_>>().join(" and "),
                    k.name,
                    k.name,
                    opens = t + need,
                    short_rho = Short(rho)
                ),
                regions: std::iter::once(k.name.clone()).chain(names).collect(),
            });
        }
    }
    for (i, &(k1, _, _, d1)) in untils.iter().enumerate() {
        for &(k2, _, _, d2) in &untils[..i] {
            if k1 == k2 {
                continue;
            }
            let span = (d1.min(d2) - t).max(0) as f64;
            let (a, b) = (&regions[k1], &regions[k2]);
            let nested = |p: usize, q: usize| {
                let (rp, rq) = (&regions[p], &regions[q]);
                worst_depth(rp, centres[p], rq, centres[q], span, config.margin)
                    <= -clearance(config, rq)
            };
            if !nested(k1, k2) && !nested(k2, k1) {
                out.push(Limitation {
                    regions: vec![a.name.clone(), b.name.clone()],
                    reason: format!(
                        "two untils keep '{}' and '{}' at once, and neither surely stays inside \
                         the other: the agent could be asked to be in both where they part",
                        a.name, b.name
                    ),
                });
            }
        }
    }
    let has_visits =
        tasks.iter().any(|t| !matches!(t.kind, TaskKind::Invariant { inside: false, .. }));
    if has_visits {
        out.extend(route_limitations(tasks, regions, config, centres, t));
    }
    let avoids = avoided(tasks);
    for (i, &(r1, _, b1)) in avoids.iter().enumerate() {
        for &(r2, _, b2) in &avoids[..i] {
            // The shield keeps regions to avoid out from the start, whatever their windows.
            if r1 == r2 {
                continue;
            }
            let (p, q) = (&regions[r1], &regions[r2]);
            let span = (b1.min(b2) - t).max(0) as f64;
            let need = 2.0 * (clearance(config, p) + clearance(config, q));
            let g = worst_gap(p, centres[r1], q, centres[r2], span, config.margin);
            if g < need {
                out.push(Limitation {
                    regions: vec![p.name.clone(), q.name.clone()],
                    reason: format!(
                        "regions to avoid '{}' and '{}' may come within {} m of each other \
                         (worst case of their motions up to t = {}), less than the {short_need} m \
                         that keeps the agent from being caught between them",
                        p.name,
                        q.name,
                        Short(g.max(0.0)),
                        b1.min(b2),
                        short_need = Short(need)
                    ),
                });
            }
        }
    }
    out
}

/// The last step any task of the specification looks at.
fn last_step(tasks: &[Task]) -> i64 {
    tasks
        .iter()
        .map(|t| match t.kind {
            TaskKind::Reach { deadline, hold, .. } => deadline + hold,
            TaskKind::Periodic { to, period, .. } => to + period,
            TaskKind::Invariant { to, .. } => to,
            TaskKind::Until { deadline, .. } => deadline,
        })
        .max()
        .unwrap_or(0)
}

/// Around regions to avoid in a specification with visits, the proof needs room: each region
/// to avoid's octagon (the region grown by its [`octagon_reach`]) must stay, in the worst case
/// of the motions up to the specification's last step, `2 (u_max + d_max + w_max)` clear of
/// every other one's octagon, of every region to visit or hold, and of every region an until
/// keeps. Then one region to avoid at most is near the agent, a target is never partly covered,
/// and routes never need a gap that could close. A region both to avoid and to visit or keep is
/// refused by name (the routes avoid it for the whole episode).
fn route_limitations(
    tasks: &[Task],
    regions: &[Region],
    config: &Config,
    centres: &[Vec2],
    t: i64,
) -> Vec<Limitation> {
    let mut out = Vec::new();
    let mut avoided: Vec<usize> = avoided(tasks).into_iter().map(|(r, _, _)| r).collect();
    avoided.sort_unstable();
    avoided.dedup();
    let w_max = avoided.iter().map(|&r| regions[r].v_max).fold(0.0f64, f64::max);
    let span = (last_step(tasks) - t).max(0) as f64;
    let room = 2.0 * (config.u_max + config.d_max + w_max);
    let reach = |r: usize| {
        if avoided.contains(&r) {
            octagon_reach(&regions[r].shape, clearance(config, &regions[r]))
        } else {
            0.0
        }
    };
    let mut check = |a: usize, b: usize, what: &str| {
        let (p, q) = (&regions[a], &regions[b]);
        let g = worst_gap(p, centres[a], q, centres[b], span, config.margin) - reach(a) - reach(b);
        if g < room {
            out.push(Limitation {
                regions: vec![p.name.clone(), q.name.clone()],
                reason: format!(
                    "region to avoid '{}' may come within {} m of {what} '{}' (worst case of \
                     their motions up to t = {}), and the shield's routes around regions to \
                     avoid need {short_room} m",
                    p.name,
                    Short(g.max(0.0)),
                    q.name,
                    t + span as i64,
                    short_room = Short(room)
                ),
            });
        }
    };
    let mut both = Vec::new();
    for (i, &a) in avoided.iter().enumerate() {
        for &b in &avoided[..i] {
            check(a, b, "the region to avoid");
        }
        for b in visited(tasks) {
            if b != a {
                check(a, b, "the region to visit or keep");
            } else {
                both.push(a);
            }
        }
    }
    for a in both {
        let name = &regions[a].name;
        out.push(Limitation {
            regions: vec![name.clone()],
            reason: format!(
                "region '{name}' is both to be avoided and to be visited or kept: the shield \
                 routes around regions to avoid for the whole episode"
            ),
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envelope::Envelope;

    fn disc(name: &str, r: f64, v: f64) -> Region {
        Region::new(name, Shape::Disc { radius: r }, v)
    }

    /// A leg adds the detour of an octagon only where the octagon can come near it: by the
    /// regions' speeds over the rest of the episode, or by their envelopes.
    #[test]
    fn legs_pay_only_for_the_octagons_that_can_reach_them() {
        let pillar = disc("pillar", 0.6, 0.0);
        let octagon = crate::route::Polygon::around(&pillar.shape, Vec2::zeros(), 0.05);
        let half = 0.5 * octagon.perimeter();
        let road = |from: Vec2, to: Vec2| Envelope::Segment { from, to };
        let a = disc("a", 0.5, 0.03).with_envelope(road(Vec2::new(1.0, 1.5), Vec2::new(9.0, 1.5)));
        let b = disc("b", 0.5, 0.03).with_envelope(road(Vec2::new(8.5, 9.0), Vec2::new(8.5, 1.0)));
        let centres = [Vec2::new(1.0, 1.5), Vec2::new(8.5, 9.0), Vec2::new(4.5, 5.5)];
        let regions = [a.clone(), b.clone(), pillar.clone()];
        let legs =
            leg_detours(&regions, &centres, 300.0, &[2], std::slice::from_ref(&octagon), 1e-9);
        // a to a stays on its road, far from the pillar; a to b may cut across near it.
        assert_eq!(legs[0], 0.0);
        assert_eq!(legs[1], half);
        assert_eq!(legs[3 + 1], 0.0);
        // Without envelopes, 300 steps at 0.03 m/step reach the pillar from anywhere.
        let free = [disc("a", 0.5, 0.03), disc("b", 0.5, 0.03), pillar.clone()];
        let legs = leg_detours(&free, &centres, 300.0, &[2], std::slice::from_ref(&octagon), 1e-9);
        assert_eq!(legs[0], half);
        // With 10 steps left they cannot.
        let legs = leg_detours(&free, &centres, 10.0, &[2], &[octagon], 1e-9);
        assert_eq!(legs[0], 0.0);
        assert!(worst_gap(&a, centres[0], &pillar, centres[2], 300.0, 1e-9) > 2.8);
        assert!(worst_gap(&free[0], centres[0], &pillar, centres[2], 300.0, 1e-9) < 0.0);
    }

    /// An until's target on a road inside the corridor stays inside it however long the
    /// episode; without the road its speed takes it out.
    #[test]
    fn a_target_on_a_road_inside_what_an_until_keeps_stays_inside() {
        let corridor = Region::new("corridor", Shape::Box { half: Vec2::new(5.5, 1.0) }, 0.0);
        let line = Envelope::Segment { from: Vec2::new(2.0, 3.0), to: Vec2::new(10.5, 3.0) };
        let pickup = disc("pickup", 0.4, 0.02);
        let centres = [Vec2::new(6.0, 3.0), Vec2::new(8.0, 3.0)];
        let free = [corridor.clone(), pickup.clone()];
        // 0.56 m of room at 0.02 m/step: 28 steps, or 27 as the division rounds.
        let room = until_room(&free, &centres, 0, &[1], 0.04, 1e-9);
        assert!((27..=28).contains(&room), "{room}");
        let kept = [corridor, pickup.with_envelope(line)];
        assert_eq!(until_room(&kept, &centres, 0, &[1], 0.04, 1e-9), i64::MAX);
        let d = worst_depth(&kept[1], centres[1], &kept[0], centres[0], 1e6, 1e-9);
        assert!((d + 0.6).abs() < 1e-8, "{d}");
    }
}
