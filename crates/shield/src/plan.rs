//! Pending events and the sequential barrier over them (paper eqs. 8-9, `docs/DESIGN.md` §3.4).
//!
//! A sequence orders the pending visit events. Simulating it forward from the agent's state at
//! time `t` with the worst-case closing speed `kappa` ([`World::closing`]: `u_max - d_max`, less
//! the exact shield's reductions for untils and moving regions to avoid) gives each event a
//! worst-case entry time `E_j`: the first event is reached after `Dist_wc(x, P_1, tau_bar_1) /
//! kappa`, each later one after the pairwise worst-case travel from the previous one;
//! an event whose release has not come waits for it, a held event adds its hold, and a periodic
//! visit that a later visit of the same task follows is left at its deadline (the plan counts
//! each visit as late as possible, so later deadlines stay where the plan put them). Visits
//! register at samples, so an entry at `E_j` happens by step `E_j + 1`: the next leg starts one
//! step later (exact for an agent already inside). The slack of an event is its deadline minus
//! `E_j`, and the barrier is the least slack.
//!
//! Every `E_j` has the form `max(alpha_j, Dist(x, P_1) / kappa + beta_j)`: the recursion
//! `max(release, previous + travel)` preserves that form. So the whole chain reduces to two
//! numbers, and
//!
//! ```text
//! b(x, t) = min(floor, reach - Dist(x, P_1) / kappa)
//! floor   = min_j (D_j - t - alpha_j)        (what no motion of the agent can change)
//! reach   = min_j (D_j - t - beta_j)         (the paper's eq. 8 chain, holds included)
//! ```
//!
//! `b` depends on `x` only through `Dist(x, P_1)`. One step on, in the worst case of the
//! targets' motion and while every drift bound is at least a step, `reach` falls by exactly
//! `1 - v_1 / kappa`, so an action that brings `Dist` down by `kappa - v_1` keeps the reach
//! branch where it was. The floor is not kept: its terms that start at the first event's own
//! entry fall by one step per step once that event is released (the others stay), and each such
//! term `floor_j` is at least its reach counterpart, so `b >= 0` gives
//! `Dist(x, P_1) <= kappa floor_j`: when such a term nears 0, the agent is within a step of the
//! first target (`docs/exact-shield.md`, "Key property").

use smallvec::SmallVec;

use crate::geometry::{Shape, Vec2, sup_inf, sup_inf_value};
use crate::route::{Goal, Zones};
use crate::task::Region;

/// A pending visit of a plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// The task it serves (index into the shield's tasks).
    pub task: usize,
    /// Region alternatives (indices into the region table), inline up to four: the chain reads
    /// them on every step.
    pub regions: SmallVec<[usize; 4]>,
    /// Which alternative the plan uses (index into `regions`).
    pub choice: usize,
    /// Earliest time a visit counts.
    pub release: i64,
    /// Latest entry time.
    pub deadline: i64,
    /// Steps to stay after entry.
    pub hold: i64,
    /// A periodic visit followed by a later visit of the same task: the plan leaves it at its
    /// deadline.
    pub depart_at_deadline: bool,
    /// Whether it is a visit of a periodic task.
    pub periodic: bool,
}

impl Event {
    /// The region the plan uses.
    #[inline]
    pub fn region(&self) -> usize {
        self.regions[self.choice]
    }

    /// An entry at `t` into its alternative `k`, not yet completing it (a hold or a wait
    /// follows, or the caller marks it completed).
    pub(crate) fn hit(&self, k: usize, t: i64) -> crate::shield::Hit {
        crate::shield::Hit {
            task: self.task,
            region: self.regions[k],
            t,
            lateness: (t - self.deadline).max(0),
            completed: false,
        }
    }
}

/// What the agent is doing about the first event of the plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Engagement {
    /// Travelling towards it.
    #[default]
    Approach,
    /// Inside it, keeping inside: before its release, or after it while a periodic visit
    /// there is not counted yet.
    Waiting,
    /// Inside it after a hit, holding until the given time.
    Holding {
        /// The last time of the hold.
        until: i64,
    },
}

impl Engagement {
    /// Its name in reports, MCAP logs and Python: `approach`, `waiting`, `holding`.
    pub fn name(self) -> &'static str {
        match self {
            Engagement::Approach => "approach",
            Engagement::Waiting => "waiting",
            Engagement::Holding { .. } => "holding",
        }
    }
}

impl std::fmt::Display for Engagement {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The geometry and speeds the chain reads.
#[derive(Debug, Clone, Copy)]
pub struct World<'a> {
    /// The region table.
    pub regions: &'a [Region],
    /// Current centre of each region.
    pub centres: &'a [Vec2],
    /// Worst-case closing speed `kappa` (m per step), positive: `u_max - d_max` for the CBF-QP,
    /// [`crate::guarantee::closing_speed`] for the exact shield (less for untils and moving
    /// regions to avoid).
    pub closing: f64,
    /// The shape the chain aims at inside each region (what `Shield` calls its entry shape:
    /// the region itself for a disc, the box with its corners rounded by the clearance for a
    /// box); distances to enter a region are measured to it.
    pub entry: &'a [Shape],
    /// Extra length any leg between two events may need to go around the regions to avoid
    /// (0 without them; `docs/exact-shield.md`).
    pub detour: f64,
    /// The regions to avoid as the first leg's measure sees them ([`crate::route`]); `None`
    /// without regions to avoid in a specification with visits.
    pub zones: Option<&'a Zones>,
}

impl<'a> World<'a> {
    /// A world without regions to avoid.
    pub fn new(
        regions: &'a [Region],
        centres: &'a [Vec2],
        closing: f64,
        entry: &'a [Shape],
    ) -> World<'a> {
        World { regions, centres, closing, entry, detour: 0.0, zones: None }
    }

    /// The first leg's distance from `x` to region `r`: the signed distance to its entry shape,
    /// or, around regions to avoid, the measure `M(x)` (`+inf` without a route).
    #[inline]
    pub fn first_leg(&self, r: usize, x: Vec2) -> f64 {
        match self.zones {
            None => self.entry[r].signed_distance(self.centres[r], x),
            Some(zones) => {
                zones.first_leg(x, &Goal { shape: self.entry[r], centre: self.centres[r] })
            }
        }
    }
}

/// The sequence reduced to the two numbers of the barrier, with what it needs for gradients.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// `min_j (D_j - t - alpha_j)`: the part of the barrier no agent motion changes.
    pub floor: f64,
    /// `min_j (D_j - t - beta_j)`; `+inf` when the first event is engaged.
    pub reach: f64,
    /// The event whose slack gives `floor`.
    pub floor_event: usize,
    /// The event whose slack gives `reach`.
    pub reach_event: usize,
    /// `d floor / dt` and `d reach / dt` with the state held fixed.
    pub dt: (f64, f64),
    /// Events whose pairwise travel terms enter `floor` (`floor_from..=floor_event`) and
    /// `reach` (`1..=reach_event`): travel `j` is from event `j - 1` to event `j`.
    pub floor_from: usize,
}

/// Options of a chain evaluation.
#[derive(Debug, Clone, Copy, Default)]
pub struct Lookahead {
    /// Inflate every pairwise distance by the two targets' speeds: the worst case one step on.
    pub inflate: bool,
    /// The earliest deadline of events that will follow the given ones (for a prefix of a
    /// sequence under construction): `tau_bar` is then exact for the prefix.
    pub later_deadline: Option<i64>,
}

impl Chain {
    /// `b(x)` given `Dist(x, P_1)` (ignored when engaged).
    #[inline]
    pub fn barrier(&self, distance: f64, closing: f64) -> f64 {
        self.floor.min(self.reach - distance / closing)
    }
}

/// Evaluates the chain of `events` at time `t`.
///
/// `tau_bar_j = min_{l >= j} (D_l - t)` bounds the drift of each target until its entry, as in
/// the paper; the drift of the target being left is bounded over its departure time. With
/// `look.inflate`, every pairwise distance grows by the speeds of its two targets (the worst case
/// of one step of target motion).
pub fn chain(
    events: &[Event],
    world: &World<'_>,
    t: i64,
    engagement: Engagement,
    look: Lookahead,
) -> Chain {
    chain_at(events, world, t as f64, engagement, look)
}

/// [`chain`] at a real time `t` (between samples), for gradients and continuous-time analysis.
pub fn chain_at(
    events: &[Event],
    world: &World<'_>,
    t: f64,
    engagement: Engagement,
    look: Lookahead,
) -> Chain {
    let s = 1.0 / world.closing;
    let n = events.len();
    let mut out = Chain {
        floor: f64::INFINITY,
        reach: f64::INFINITY,
        floor_event: 0,
        reach_event: 0,
        dt: (0.0, 0.0),
        floor_from: 0,
    };
    if n == 0 {
        return out;
    }
    let tf = t;
    // tau_bar_j, backwards.
    let mut tau_bar = [0.0f64; 16];
    let mut tau_vec;
    let tau: &mut [f64] = if n <= 16 {
        &mut tau_bar[..n]
    } else {
        tau_vec = vec![0.0; n];
        &mut tau_vec
    };
    let mut m = look.later_deadline.map_or(f64::INFINITY, |d| d as f64 - tf);
    for j in (0..n).rev() {
        m = m.min(events[j].deadline as f64 - tf);
        // A target drifts for the time left, never for a negative one (past a deadline: the
        // paper's remaining time is non-negative).
        tau[j] = if m > 0.0 { m } else { 0.0 };
    }
    let speed = |e: &Event| world.regions[e.region()].v_max;

    // Event 1. alpha: value, its t-derivative, and where it comes from.
    let e1 = &events[0];
    let r1 = e1.release as f64 - tf;
    let d1 = e1.deadline as f64 - tf;
    let wait1 = if e1.depart_at_deadline { d1 } else { f64::NEG_INFINITY };
    let v1 = speed(e1);
    let (mut alpha, mut alpha_dt, mut beta, mut beta_dt): (f64, f64, f64, f64);
    let (mut dep_alpha, mut dep_alpha_dt, mut dep_beta, mut t_dep);
    // d t_dep / dt: -1 but for an agent waiting inside past the release (departure fixed).
    let mut t_dep_dt = -1.0;
    // The event the departure time's alpha part originates at (a release or a deadline wait).
    let mut dep_from = 0;
    match engagement {
        Engagement::Holding { until } => {
            // Entry is done; the event has no slack of its own, only its remaining hold.
            let rest = until as f64 - tf;
            (beta_dt, dep_alpha, dep_alpha_dt, dep_beta, t_dep) =
                (0.0, rest, -1.0, f64::NEG_INFINITY, rest);
        }
        Engagement::Waiting | Engagement::Approach => {
            // Entry cannot lie in the past: an agent deep inside the first region is not
            // credited with time it never spent there (that would shorten a hold to come).
            (alpha, alpha_dt) = if r1 > 0.0 { (r1, -1.0) } else { (0.0, 0.0) };
            (beta, beta_dt) = if engagement == Engagement::Waiting {
                (f64::NEG_INFINITY, 0.0)
            } else {
                (s * v1 * tau[0], if tau[0] > 0.0 { -s * v1 } else { 0.0 })
            };
            out.floor = d1 - alpha;
            out.reach = d1 - beta;
            out.dt = (-1.0 - alpha_dt, -1.0 - beta_dt);
            let h = e1.hold as f64;
            // Visits register at samples: an entry at E happens by step E + 1 at the latest
            // (an agent already waiting inside enters exactly at the release).
            let late = if engagement == Engagement::Waiting { 0.0 } else { 1.0 };
            (dep_alpha, dep_alpha_dt) =
                if wait1 > alpha + late { (wait1 + h, -1.0) } else { (alpha + late + h, alpha_dt) };
            dep_beta = beta + late + h;
            (t_dep, t_dep_dt) = if engagement == Engagement::Waiting {
                (dep_alpha, dep_alpha_dt)
            } else {
                drift_time(tau[0].max(wait1), h)
            };
        }
    }

    let mut prev = e1;
    for j in 1..n {
        let e = &events[j];
        let (rp, rj) = (prev.region(), e.region());
        let (vp, vj) = (world.regions[rp].v_max, world.regions[rj].v_max);
        let gap = sup_inf_value(
            &world.regions[rp].shape,
            world.centres[rp],
            &world.entry[rj],
            world.centres[rj],
        );
        let gap = if look.inflate { gap + vp + vj } else { gap } + world.detour;
        let travel = s * (gap + vp * t_dep + vj * tau[j]);
        let travel_dt = s * (vp * t_dep_dt - if tau[j] > 0.0 { vj } else { 0.0 });
        let release = e.release as f64 - tf;
        let arrive = dep_alpha + travel;
        let alpha_from;
        if release > arrive {
            (alpha, alpha_dt, alpha_from) = (release, -1.0, j);
        } else {
            (alpha, alpha_dt, alpha_from) = (arrive, dep_alpha_dt + travel_dt, dep_from);
        }
        beta = dep_beta + travel;
        beta_dt += travel_dt;
        let dj = e.deadline as f64 - tf;
        if dj - alpha < out.floor {
            out.floor = dj - alpha;
            out.floor_event = j;
            out.floor_from = alpha_from;
            out.dt.0 = -1.0 - alpha_dt;
        }
        if dj - beta < out.reach {
            out.reach = dj - beta;
            out.reach_event = j;
            out.dt.1 = -1.0 - beta_dt;
        }
        let wait = if e.depart_at_deadline { dj } else { f64::NEG_INFINITY };
        let h = e.hold as f64;
        (dep_alpha, dep_alpha_dt, dep_from) = if wait > alpha + 1.0 {
            (wait + h, -1.0, j)
        } else {
            (alpha + 1.0 + h, alpha_dt, alpha_from)
        };
        dep_beta = beta + 1.0 + h;
        (t_dep, t_dep_dt) = drift_time(tau[j].max(wait), h);
        prev = e;
    }
    if engagement != Engagement::Approach {
        out.reach = f64::INFINITY;
    }
    out
}

/// How long the target being left may drift before the departure, `max(time, 0) + hold`, and
/// its derivative in `t`.
#[inline]
fn drift_time(time: f64, hold: f64) -> (f64, f64) {
    if time > 0.0 { (time + hold, -1.0) } else { (hold, 0.0) }
}

/// The barrier value and its gradients, for the CBF-QP.
#[derive(Debug, Clone, PartialEq)]
pub struct BarrierGradient {
    /// `b(x, t)`.
    pub value: f64,
    /// `db/dx`.
    pub dx: Vec2,
    /// `db/dc_i` for every region centre.
    pub dc: Vec<Vec2>,
    /// `db/dt`.
    pub dt: f64,
}

/// `b(x, t)` with its gradients with respect to the agent position, every target centre and
/// time (one-sided at the kinks of the `min`/`max` it is built from).
pub fn barrier_gradient(
    events: &[Event],
    world: &World<'_>,
    x: Vec2,
    t: f64,
    engagement: Engagement,
) -> BarrierGradient {
    let c = chain_at(events, world, t, engagement, Lookahead::default());
    chain_gradient(&c, events, world, x, engagement, 0.0)
}

/// [`barrier_gradient`] from the chain `c` of `events` already evaluated at this time, with
/// the agent's distance to the first region lengthened by `shrink` (m): the barrier that asks
/// for entries at least `shrink` inside the first region. With `shrink = 0` its value is
/// exactly [`Chain::barrier`].
pub fn chain_gradient(
    c: &Chain,
    events: &[Event],
    world: &World<'_>,
    x: Vec2,
    engagement: Engagement,
    shrink: f64,
) -> BarrierGradient {
    chain_piece_gradient(c, events, world, x, engagement, shrink, false)
}

/// [`chain_gradient`], or with `reach`, the value and gradients of the reach piece
/// `reach - (Dist(x, P_1) + shrink) / world.closing` alone while approaching, whichever piece
/// of the minimum is the least: the part of the barrier an action can change (the paper's
/// barrier, eq. 8, which has no piece that does not depend on `x`).
pub fn chain_piece_gradient(
    c: &Chain,
    events: &[Event],
    world: &World<'_>,
    x: Vec2,
    engagement: Engagement,
    shrink: f64,
    reach_piece: bool,
) -> BarrierGradient {
    let mut g = BarrierGradient {
        value: c.floor,
        dx: Vec2::zeros(),
        dc: vec![Vec2::zeros(); world.regions.len()],
        dt: c.dt.0,
    };
    if events.is_empty() {
        return g;
    }
    let s = 1.0 / world.closing;
    // Pairwise terms `from..=to` (travel j from event j-1 to j) enter with coefficient -s.
    let add_travel = |g: &mut BarrierGradient, from: usize, to: usize| {
        for j in from.max(1)..=to {
            let (rp, rj) = (events[j - 1].region(), events[j].region());
            let (_, ga, gb) = sup_inf(
                &world.regions[rp].shape,
                world.centres[rp],
                &world.entry[rj],
                world.centres[rj],
            );
            g.dc[rp] -= s * ga;
            g.dc[rj] -= s * gb;
        }
    };
    let r1 = events[0].region();
    let shape = &world.entry[r1];
    let distance = shape.signed_distance(world.centres[r1], x) + shrink;
    // As `Chain::barrier` computes it, so that the two agree to the bit.
    let reach = c.reach - distance / world.closing;
    let via_reach = engagement == Engagement::Approach && (reach_piece || reach < c.floor);
    if via_reach {
        g.value = reach;
        g.dt = c.dt.1;
        let n = shape.signed_distance_gradient(world.centres[r1], x);
        g.dx = -s * n;
        g.dc[r1] += s * n;
        add_travel(&mut g, 1, c.reach_event);
    } else {
        add_travel(&mut g, c.floor_from + 1, c.floor_event);
    }
    g
}
