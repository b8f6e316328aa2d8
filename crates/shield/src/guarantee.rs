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
    sup_signed_distance(&p.shape, world.centres[region], &k.shape, world.centres[keep.region])
        + (p.v_max + k.v_max) * span
        <= -keep.rho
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
    let untils: Vec<(usize, &Vec<usize>, i64)> = tasks
        .iter()
        .filter_map(|task| match &task.kind {
            TaskKind::Until { keep, regions, deadline, .. } => Some((*keep, regions, *deadline)),
            _ => None,
        })
        .collect();
    for &(keep, targets, deadline) in &untils {
        let k = &regions[keep];
        let rho = clearance(config, k);
        let span = (deadline - t).max(0) as f64;
        let inside = |p: usize| {
            let r = &regions[p];
            sup_signed_distance(&r.shape, centres[p], &k.shape, centres[keep])
                + (r.v_max + k.v_max) * span
                <= -rho
        };
        // Every alternative: the agent may enter any of them, and the shield then waits or
        // holds there.
        if !targets.iter().all(|&p| inside(p)) {
            let names: Vec<String> =
                targets.iter().filter(|&&p| !inside(p)).map(|&p| regions[p].name.clone()).collect();
            out.push(Limitation {
                reason: format!(
                    "until: {} may not lie inside '{}' shrunk by d_max + v_max = {short_rho} m at \
                     every step up to t = {deadline} (worst case of both motions from their \
                     starts), so a visit there could need leaving '{}' (every alternative of an \
                     until's target must stay inside what it keeps)",
                    names.iter().map(|n| format!("'{n}'")).collect::<Vec<_>>().join(" and "),
                    k.name,
                    k.name,
                    short_rho = Short(rho)
                ),
                regions: std::iter::once(k.name.clone()).chain(names).collect(),
            });
        }
    }
    for (i, &(k1, _, d1)) in untils.iter().enumerate() {
        for &(k2, _, d2) in &untils[..i] {
            if k1 == k2 {
                continue;
            }
            let span = (d1.min(d2) - t).max(0) as f64;
            let (a, b) = (&regions[k1], &regions[k2]);
            let drift = (a.v_max + b.v_max) * span;
            let nested = |p: usize, q: usize| {
                sup_signed_distance(&regions[p].shape, centres[p], &regions[q].shape, centres[q])
                    + drift
                    <= -clearance(config, &regions[q])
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
            let g = gap(&p.shape, centres[r1], &q.shape, centres[r2]) - (p.v_max + q.v_max) * span;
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
        let g = gap(&p.shape, centres[a], &q.shape, centres[b])
            - (p.v_max + q.v_max) * span
            - reach(a)
            - reach(b);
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
