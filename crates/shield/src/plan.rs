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
    /// The extra length of a leg from region `from` to region `to` around the regions to
    /// avoid: the zones' own for that leg (`Zones::legs`, only the octagons that can come near
    /// it), else `detour`.
    #[inline(always)]
    pub fn leg_detour(&self, from: usize, to: usize) -> f64 {
        match self.zones.and_then(|z| z.legs.get(from * self.regions.len() + to)) {
            Some(&d) => d,
            None => self.detour,
        }
    }

    /// A world without regions to avoid.
    pub fn new(
        regions: &'a [Region],
        centres: &'a [Vec2],
        closing: f64,
        entry: &'a [Shape],
    ) -> World<'a> {
        World { regions, centres, closing, entry, detour: 0.0, zones: None }
    }

    /// The worst-case distance from anywhere in region `from` to the entry shape of region
    /// `to`, as the regions are now (`sup_inf_value`): a leg of the chain between two events.
    #[inline]
    pub fn gap(&self, from: usize, to: usize) -> f64 {
        sup_inf_value(
            &self.regions[from].shape,
            self.centres[from],
            &self.entry[to],
            self.centres[to],
        )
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
    chain_tailed(events, None, world, t, engagement, look)
}

/// How many events of a plan its chain evaluates afresh at every step; the events after them
/// are summarised once per plan ([`Tail`]).
pub const HEAD: usize = 4;

/// The events of a plan after its first [`HEAD`], summarised when the plan was made (at time
/// `t0`, with the regions where they were then), so that a step's chain costs the same for a
/// plan of ten events as for one of ten thousand (`docs/exact-shield.md`, "Long plans").
///
/// Each later event's travel term `s (gap + v_p t_dep + v_j tau_j)` is taken at `t0`. One step
/// on, its distance grows by at most both regions' speeds while both drift bounds shrink by as
/// much, so the value at `t0` bounds every later one: the summary is the worst case the chain
/// would compute, never less. With travels fixed, the recursion `A_j = max(R_j, A_dep + travel)`
/// composes into `A_j = max(a_j, x + p_j)` of the head's last departure `x`, and the tail's
/// least slacks into three numbers: `floor = min(f1, f2 - x)`, `reach = g - y` (`y` the
/// departure of the reach branch), all in absolute time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tail {
    /// The first event it summarises.
    pub(crate) from: usize,
    /// The earliest deadline among its events.
    pub(crate) due: f64,
    /// `min_j (D_j - a_j)`.
    f1: f64,
    /// `min_j (D_j - p_j)`.
    f2: f64,
    /// `min_j (D_j - q_j)`, with `B_j = y + q_j`.
    g: f64,
}

impl Tail {
    /// The summary of `events` past [`HEAD`] at time `t0` in `world`; `None` for a plan no
    /// longer than the head.
    pub fn build(events: &[Event], world: &World<'_>, t0: i64) -> Option<Tail> {
        let n = events.len();
        if n <= HEAD {
            return None;
        }
        let (s, tf) = (1.0 / world.closing, t0 as f64);
        // The earliest deadline from each event on, absolute.
        let mut due = vec![f64::INFINITY; n + 1];
        for j in (0..n).rev() {
            due[j] = due[j + 1].min(events[j].deadline as f64);
        }
        let tau = |j: usize| {
            let m = due[j] - tf;
            if m > 0.0 { m } else { 0.0 }
        };
        let wait = |e: &Event| {
            if e.depart_at_deadline { e.deadline as f64 - tf } else { f64::NEG_INFINITY }
        };
        let last = &events[HEAD - 1];
        let (mut t_dep, _) = drift_time(tau(HEAD - 1).max(wait(last)), last.hold as f64);
        // The departure from the previous event: A_dep = max(ca, x + da), B_dep = y + db.
        let (mut ca, mut da, mut db) = (f64::NEG_INFINITY, 0.0, 0.0);
        let (mut f1, mut f2, mut g) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let mut prev = last;
        for (j, e) in events.iter().enumerate().skip(HEAD) {
            let (rp, rj) = (prev.region(), e.region());
            let (vp, vj) = (world.regions[rp].v_max, world.regions[rj].v_max);
            let gap = world.gap(rp, rj) + world.leg_detour(rp, rj);
            let travel = s * (gap + vp * t_dep + vj * tau(j));
            let d = e.deadline as f64;
            let (ac, ad) = ((e.release as f64).max(ca + travel), da + travel);
            let bd = db + travel;
            f1 = f1.min(d - ac);
            f2 = f2.min(d - ad);
            g = g.min(d - bd);
            let h = e.hold as f64;
            let w = if e.depart_at_deadline { d } else { f64::NEG_INFINITY };
            (ca, da, db) = ((w + h).max(ac + 1.0 + h), ad + 1.0 + h, bd + 1.0 + h);
            t_dep = drift_time(tau(j).max(wait(e)), h).0;
            prev = e;
        }
        Some(Tail { from: HEAD, due: due[HEAD], f1, f2, g })
    }

    /// The tail's least slacks `(floor, reach)` when the head's last event is left at
    /// `dep_alpha` (and the reach branch at `dep_beta`), relative to the time `tf`.
    #[inline]
    pub(crate) fn close(&self, tf: f64, dep_alpha: f64, dep_beta: f64) -> (f64, f64) {
        (self.f1.min(self.f2 - (tf + dep_alpha)), self.g - (tf + dep_beta))
    }
}

/// [`chain_at`] of a plan whose events past `tail.from` are summarised in `tail` (built for
/// these events): the head is evaluated afresh, the tail closed from its last departure.
pub(crate) fn chain_tailed(
    events: &[Event],
    tail: Option<&Tail>,
    world: &World<'_>,
    t: f64,
    engagement: Engagement,
    look: Lookahead,
) -> Chain {
    let tail = tail.filter(|tl| events.len() > tl.from);
    let events = match tail {
        Some(tl) => &events[..tl.from],
        None => events,
    };
    let n = events.len();
    if n == 0 {
        return Run::empty();
    }
    // tau_bar_j, backwards: the earliest deadline from event j on (and after the events
    // given), never a negative time (past a deadline, the paper's remaining time is 0).
    let mut tau_bar = [0.0f64; 16];
    let mut tau_vec;
    let tau: &mut [f64] = if n <= 16 {
        &mut tau_bar[..n]
    } else {
        tau_vec = vec![0.0; n];
        &mut tau_vec
    };
    let mut m = look.later_deadline.map_or(f64::INFINITY, |d| d as f64 - t);
    if let Some(tl) = tail {
        m = m.min(tl.due - t);
    }
    for j in (0..n).rev() {
        m = m.min(events[j].deadline as f64 - t);
        tau[j] = if m > 0.0 { m } else { 0.0 };
    }
    let mut run = Run::begin(&events[0], tau[0], world, t, engagement);
    for (j, e) in events.iter().enumerate().skip(1) {
        run.step(e, j, tau[j], world, look.inflate);
    }
    run.finish(tail, engagement)
}

/// The chain's recursion part-way along a sequence: its slacks so far and what the next
/// event's terms are built from. [`chain_tailed`] runs it over a plan; the plan search extends
/// one per prefix, so that each prefix it tries costs one event, not the whole prefix
/// (`search::Dfs`). The drift bound `tau_j` of each event is given with it: the earliest
/// deadline from it on, which adding later events never changes (each comes from those not yet
/// placed, whose earliest deadline is already counted).
#[derive(Debug, Clone)]
pub(crate) struct Run {
    out: Chain,
    s: f64,
    tf: f64,
    alpha_dt: f64,
    beta: f64,
    beta_dt: f64,
    dep_alpha: f64,
    dep_alpha_dt: f64,
    dep_beta: f64,
    t_dep: f64,
    t_dep_dt: f64,
    /// The event the departure time's alpha part originates at (a release or a deadline wait).
    dep_from: usize,
    /// The region of the last event.
    prev: usize,
}

impl Run {
    /// The chain of no events.
    fn empty() -> Chain {
        Chain {
            floor: f64::INFINITY,
            reach: f64::INFINITY,
            floor_event: 0,
            reach_event: 0,
            dt: (0.0, 0.0),
            floor_from: 0,
        }
    }

    /// The recursion after the first event `e1` (drift bound `tau0`) at time `tf`.
    #[inline]
    pub(crate) fn begin(
        e1: &Event,
        tau0: f64,
        world: &World<'_>,
        tf: f64,
        engagement: Engagement,
    ) -> Run {
        let s = 1.0 / world.closing;
        let mut out = Run::empty();
        // Event 1. alpha: value, its t-derivative, and where it comes from.
        let r1 = e1.release as f64 - tf;
        let d1 = e1.deadline as f64 - tf;
        let wait1 = if e1.depart_at_deadline { d1 } else { f64::NEG_INFINITY };
        let v1 = world.regions[e1.region()].v_max;
        let (alpha, alpha_dt, beta, beta_dt): (f64, f64, f64, f64);
        let (dep_alpha, dep_alpha_dt, dep_beta, t_dep);
        // d t_dep / dt: -1 but for an agent waiting inside past the release (departure fixed).
        let mut t_dep_dt = -1.0;
        match engagement {
            Engagement::Holding { until } => {
                // Entry is done; the event has no slack of its own, only its remaining hold.
                let rest = until as f64 - tf;
                (beta, beta_dt, dep_alpha, dep_alpha_dt, dep_beta, t_dep) =
                    (f64::NEG_INFINITY, 0.0, rest, -1.0, f64::NEG_INFINITY, rest);
                alpha_dt = 0.0;
            }
            Engagement::Waiting | Engagement::Approach => {
                // Entry cannot lie in the past: an agent deep inside the first region is not
                // credited with time it never spent there (that would shorten a hold to come).
                (alpha, alpha_dt) = if r1 > 0.0 { (r1, -1.0) } else { (0.0, 0.0) };
                (beta, beta_dt) = if engagement == Engagement::Waiting {
                    (f64::NEG_INFINITY, 0.0)
                } else {
                    (s * v1 * tau0, if tau0 > 0.0 { -s * v1 } else { 0.0 })
                };
                out.floor = d1 - alpha;
                out.reach = d1 - beta;
                out.dt = (-1.0 - alpha_dt, -1.0 - beta_dt);
                let h = e1.hold as f64;
                // Visits register at samples: an entry at E happens by step E + 1 at the
                // latest (an agent already waiting inside enters exactly at the release).
                let late = if engagement == Engagement::Waiting { 0.0 } else { 1.0 };
                (dep_alpha, dep_alpha_dt) = if wait1 > alpha + late {
                    (wait1 + h, -1.0)
                } else {
                    (alpha + late + h, alpha_dt)
                };
                dep_beta = beta + late + h;
                (t_dep, t_dep_dt) = if engagement == Engagement::Waiting {
                    (dep_alpha, dep_alpha_dt)
                } else {
                    drift_time(tau0.max(wait1), h)
                };
            }
        }
        Run {
            out,
            s,
            tf,
            alpha_dt,
            beta,
            beta_dt,
            dep_alpha,
            dep_alpha_dt,
            dep_beta,
            t_dep,
            t_dep_dt,
            dep_from: 0,
            prev: e1.region(),
        }
    }

    /// The recursion extended by event `e`, the `j`-th (drift bound `tau_j`); with `inflate`,
    /// its distance from the previous event grows by both targets' speeds (the worst case one
    /// step on).
    #[inline]
    pub(crate) fn step(
        &mut self,
        e: &Event,
        j: usize,
        tau_j: f64,
        world: &World<'_>,
        inflate: bool,
    ) {
        let (s, tf) = (self.s, self.tf);
        let (rp, rj) = (self.prev, e.region());
        let (vp, vj) = (world.regions[rp].v_max, world.regions[rj].v_max);
        let gap = world.gap(rp, rj);
        let gap = if inflate { gap + vp + vj } else { gap } + world.leg_detour(rp, rj);
        let travel = s * (gap + vp * self.t_dep + vj * tau_j);
        let travel_dt = s * (vp * self.t_dep_dt - if tau_j > 0.0 { vj } else { 0.0 });
        let release = e.release as f64 - tf;
        let arrive = self.dep_alpha + travel;
        let (alpha, alpha_from);
        if release > arrive {
            (alpha, self.alpha_dt, alpha_from) = (release, -1.0, j);
        } else {
            (alpha, self.alpha_dt, alpha_from) =
                (arrive, self.dep_alpha_dt + travel_dt, self.dep_from);
        }
        self.beta = self.dep_beta + travel;
        self.beta_dt += travel_dt;
        let dj = e.deadline as f64 - tf;
        let out = &mut self.out;
        if dj - alpha < out.floor {
            out.floor = dj - alpha;
            out.floor_event = j;
            out.floor_from = alpha_from;
            out.dt.0 = -1.0 - self.alpha_dt;
        }
        if dj - self.beta < out.reach {
            out.reach = dj - self.beta;
            out.reach_event = j;
            out.dt.1 = -1.0 - self.beta_dt;
        }
        let wait = if e.depart_at_deadline { dj } else { f64::NEG_INFINITY };
        let h = e.hold as f64;
        (self.dep_alpha, self.dep_alpha_dt, self.dep_from) = if wait > alpha + 1.0 {
            (wait + h, -1.0, j)
        } else {
            (alpha + 1.0 + h, self.alpha_dt, alpha_from)
        };
        self.dep_beta = self.beta + 1.0 + h;
        (self.t_dep, self.t_dep_dt) = drift_time(tau_j.max(wait), h);
        self.prev = rj;
    }

    /// The chain so far, closed by `tail` (when the events run past its start), for the
    /// engagement it began with.
    #[inline]
    pub(crate) fn finish(&self, tail: Option<&Tail>, engagement: Engagement) -> Chain {
        let mut out = self.out.clone();
        if let Some(tl) = tail {
            let last = tl.from - 1;
            let (floor, reach) = tl.close(self.tf, self.dep_alpha, self.dep_beta);
            if floor < out.floor {
                (out.floor, out.floor_event, out.floor_from, out.dt.0) = (floor, last, last, 0.0);
            }
            if reach < out.reach {
                (out.reach, out.reach_event, out.dt.1) = (reach, last, 0.0);
            }
        }
        if engagement != Engagement::Approach {
            out.reach = f64::INFINITY;
        }
        out
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::search::{Progress, task_events};
    use crate::task::compile;

    /// A small xorshift: uniform in [-1, 1).
    fn draw(state: &mut u64) -> f64 {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        (*state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    /// A long plan's tail, summarised at `t0`, is the chain's own value there and never above
    /// it later, whatever the regions do within their speed bounds: the summary is the worst
    /// case (`Tail`).
    #[test]
    fn a_tail_bounds_the_chain_from_below_as_the_regions_move() {
        let disc = |name: &str, r: f64, v: f64| Region {
            name: name.into(),
            shape: Shape::Disc { radius: r },
            v_max: v,
            envelope: None,
        };
        let regions = vec![disc("a", 0.5, 0.002), disc("b", 0.6, 0.001), disc("c", 0.4, 0.0)];
        let spec = stl::parse("G[0,3000] F[0,140] (a | b) & F[400,500] G[0,5] c").unwrap();
        let tasks = compile(&spec, &regions).unwrap();
        let entry: Vec<Shape> = regions.iter().map(|r| r.shape).collect();
        let mut rng = 0x2545_F491_4F6C_DD1Du64;
        for case in 0..20 {
            let mut centres: Vec<Vec2> = (0..3)
                .map(|_| Vec2::new(5.0 + 4.0 * draw(&mut rng), 5.0 + 4.0 * draw(&mut rng)))
                .collect();
            let mut events: Vec<Event> = tasks
                .iter()
                .enumerate()
                .flat_map(|(i, task)| task_events(task, i, Progress::start(task)))
                .collect();
            events.sort_by_key(|e| e.deadline);
            for e in &mut events {
                e.choice = usize::from(draw(&mut rng) > 0.0) % e.regions.len();
            }
            assert!(events.len() > HEAD);
            let t0 = (10.0 * (draw(&mut rng) + 1.0)) as i64;
            let world = World::new(&regions, &centres, 0.15, &entry);
            let tail = Tail::build(&events, &world, t0).expect("a tail");
            for engagement in [Engagement::Approach, Engagement::Waiting] {
                let full = chain(&events, &world, t0, engagement, Lookahead::default());
                let tailed = chain_tailed(
                    &events,
                    Some(&tail),
                    &world,
                    t0 as f64,
                    engagement,
                    Lookahead::default(),
                );
                assert!(
                    (full.floor - tailed.floor).abs() <= 1e-9,
                    "case {case}: {full:?} {tailed:?}"
                );
                assert!((full.reach - tailed.reach).abs() <= 1e-9 || full.reach == tailed.reach);
            }
            for t in t0 + 1..t0 + 120 {
                for (c, r) in centres.iter_mut().zip(&regions) {
                    *c += Vec2::new(draw(&mut rng), draw(&mut rng)).normalize() * r.v_max;
                }
                let world = World::new(&regions, &centres, 0.15, &entry);
                let look = Lookahead::default();
                let full = chain(&events, &world, t, Engagement::Approach, look);
                let tailed = chain_tailed(
                    &events,
                    Some(&tail),
                    &world,
                    t as f64,
                    Engagement::Approach,
                    look,
                );
                assert!(tailed.floor <= full.floor + 1e-9, "case {case}, t = {t}");
                assert!(tailed.reach <= full.reach + 1e-9, "case {case}, t = {t}");
            }
        }
    }
}
