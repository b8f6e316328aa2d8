//! The shield's common step, in one pass (`docs/exact-shield.md`, "The common step").
//!
//! Most steps of an episode are alike: the agent is in none of the regions of the plan's first
//! event, so registering visits changes nothing but the engagement, which becomes (or stays)
//! approaching (a wait or a hold the agent has left is broken off); the chain is evaluated for
//! the plan's choice (and, where it has a chance, for each other alternative of the first
//! event); and the exact shield's requirement is the input disc and the first event's disc
//! (within a step of the chain's floor, with the chain evaluated a step on).
//! [`Shield::lean_step`] computes that step with the same arithmetic as the general path
//! (`register`, `choose_alternative`, `exact`), so it gives the same bits, without the general
//! path's bookkeeping: no engagement cases, no constraint lists, no copies of the chain. It
//! declines (returns `None`, having changed nothing) wherever the general path would do
//! something else, and the general path then runs from the same state:
//!
//! - the plan is empty while waiting or holding (an empty plan while approaching it takes: no
//!   barrier, and only the input disc);
//! - the agent is inside an alternative of the first event (a visit to register, a wait or a
//!   hold going on; a wait or a hold inside the plan's choice that registers nothing new,
//!   and the start of such a wait, have a common step of their own,
//!   [`Shield::lean_engaged`]);
//! - the first event's entry shape is not a disc, or no action meets both discs.
//!
//! Only specifications without untils and (for the exact shield) without regions to keep or
//! avoid take it ([`Shield::lean`]); the CBF-QP never does (it needs the barrier's gradient).
//! Builds with debug assertions run the general path beside it on every step it takes and
//! check that both give the same bits.

use crate::exact::{Disc, project_two};
use crate::geometry::{Shape, Vec2, sup_inf_value};
use crate::plan::{Engagement, Event};
use crate::shield::{Hit, Mode, Shield, tame};
use crate::task::Region;

/// The engagements [`Shield::lean_chain_at`] evaluates the chain for (`Engagement`'s cases,
/// as a constant so that each has its own code).
const APPROACH: u8 = 0;
/// See [`APPROACH`].
const WAITING: u8 = 1;
/// See [`APPROACH`].
const HOLDING: u8 = 2;

/// What the common step decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LeanStep {
    /// The action to execute.
    pub(crate) action: Vec2,
    /// `b(x_t, t)`.
    pub(crate) barrier: f64,
    /// Whether the requirements could all be met.
    pub(crate) feasible: bool,
    /// The first event's alternative the barrier chose (index into its regions).
    pub(crate) choice: usize,
}

impl Shield {
    /// Whether this shield's steps may take [`lean_step`](Self::lean_step): no untils and no
    /// regions to avoid among visits, and for the exact shield no regions to keep or avoid at
    /// all (an until keeps one); never for the CBF-QP.
    pub(crate) fn lean_applies(&self) -> bool {
        match self.config.mode {
            Mode::Exact => !self.has_keeps && self.avoid.is_none(),
            // Around regions to avoid each leg has its own detour (`World::leg_detour`), which
            // the common step does not read.
            Mode::None => !self.has_untils && self.avoid.is_none(),
            Mode::CbfQp => false,
        }
    }

    /// The common step at `(x, self.t)` with the learner's action `u_rl`, or `None` where the
    /// general path must run (see the module's documentation). Changes nothing.
    #[inline]
    pub(crate) fn lean_step(&self, x: Vec2, u_rl: Vec2) -> Option<LeanStep> {
        #[cfg(debug_assertions)]
        assert_eq!(self.lean_plan, LeanPlan::of(&self.plan, &self.regions, &self.entry, self.tail));
        let Some(first) = self.plan.first() else {
            if self.engagement != Engagement::Approach {
                return None;
            }
            // Nothing left to visit: no barrier, and the exact shield only bounds the input.
            let action = match self.config.mode {
                Mode::Exact => {
                    let input = Disc { centre: Vec2::zeros(), radius: self.config.u_max };
                    let u = tame(u_rl, self.config.u_max);
                    project_two(u, &input, &input).unwrap_or(u)
                }
                _ => u_rl,
            };
            let (barrier, feasible, choice) = (f64::INFINITY, true, 0);
            return Some(LeanStep { action, barrier, feasible, choice });
        };
        // A visit to register: the general path's business. Outside every alternative,
        // `register` only sets the engagement to approaching (a wait or a hold the agent has
        // left is broken off), and the step goes on from there.
        let alts = &self.lean_plan.first[..];
        if alts.iter().any(|a| a.shape.contains(self.centres[a.region], x)) {
            return None;
        }
        // The alternative with the highest barrier (`choose_alternative`, in its order).
        let closing = self.closing;
        let planned = alts.get(first.choice)?;
        let (floor, reach) = self.lean_chain(planned);
        let d0 = planned.entry.signed_distance(self.centres[planned.region], x);
        let mut best = (floor.min(reach - d0 / closing), first.choice, floor, reach);
        if alts.len() >= 2 {
            let tau = self.lean_plan.due - self.t;
            for (k, a) in alts.iter().enumerate() {
                if k == best.1 {
                    continue;
                }
                let dist = a.entry.signed_distance(self.centres[a.region], x);
                let arrive = (dist + a.v_max * tau as f64) / closing;
                if (first.deadline - self.t) as f64 - arrive <= best.0 {
                    continue;
                }
                let (floor, reach) = self.lean_chain(a);
                let b = floor.min(reach - dist / closing);
                if b > best.0 {
                    best = (b, k, floor, reach);
                }
            }
        }
        let (barrier, choice, floor, reach) = best;
        let action = match self.config.mode {
            Mode::None => return Some(LeanStep { action: u_rl, barrier, feasible: true, choice }),
            Mode::Exact => tame(u_rl, self.config.u_max),
            Mode::CbfQp => return None,
        };
        // The exact shield's two discs (`exact`, `first_event_levels` while approaching).
        let chosen = alts.get(choice)?;
        let Shape::Disc { radius } = chosen.entry else { return None };
        let (cfg, v) = (&self.config, chosen.v_max);
        let stay = radius - cfg.d_max - v - cfg.margin;
        let reach_level = self.lean_reach_level(chosen, radius, floor, reach);
        // A sure entry: once released, or before it a wait whose chain a step on keeps its
        // floor (`first_event_levels`).
        let enter = if self.t + 1 >= first.release
            || reach_level < stay
                && self.lean_chain_at::<WAITING>(chosen, self.t + 1, true, 0).0 >= 0.0
        {
            stay
        } else {
            f64::NEG_INFINITY
        };
        // `exact`'s closed form: the input disc cut by the first event's disc (written out
        // here and in `lean_engaged`: as one helper it cost this step 7 instructions more).
        let level = reach_level.max(enter);
        let (level, feasible) =
            if level > f64::NEG_INFINITY { (level, true) } else { (radius, false) };
        let input = Disc { centre: Vec2::zeros(), radius: cfg.u_max };
        let disc = Disc { centre: self.centres[chosen.region] - x, radius: level };
        let action = project_two(action, &input, &disc)?;
        Some(LeanStep { action, barrier, feasible, choice })
    }

    /// The level of the reach branch at `t + 1` for the first event's alternative `chosen`
    /// (an entry disc of `radius`), from its approaching chain's `floor` and `reach` now
    /// (`first_event_levels`' `reach`): `-inf` where the branch does not hold.
    #[inline(always)]
    fn lean_reach_level(&self, chosen: &LeanRegion, radius: f64, floor: f64, reach: f64) -> f64 {
        let (cfg, v, closing) = (&self.config, chosen.v_max, self.closing);
        if floor >= 1.0 {
            let reach = reach - 1.0 + v / closing;
            radius + reach * closing - v - cfg.d_max - cfg.margin
        } else if floor < 0.0 {
            f64::NEG_INFINITY
        } else {
            // Within a step of the floor: the chain one step on, every distance grown by a
            // step of both targets' motion, says whether the reach branch still holds.
            let (floor, reach) = self.lean_chain_at::<APPROACH>(chosen, self.t + 1, true, 0);
            if floor >= 0.0 {
                radius + reach * closing - v - cfg.d_max - cfg.margin
            } else {
                f64::NEG_INFINITY
            }
        }
    }

    /// The common step while the agent is engaged inside the plan's choice for its first
    /// event, at `(x, self.t)` with the learner's action `u_rl`: a hold before its end, or a
    /// wait (going on, or starting as the agent arrives), before the release or after it when
    /// counting the periodic visit there cannot plan fewer visits (so `register` only notes
    /// the hit, and the agent waits). The same arithmetic as the general path (`register`,
    /// `choose_alternative` while engaged, `exact` with `first_event_levels`' holding and
    /// waiting cases); `None` (having changed nothing) wherever that path would do something
    /// else: the agent outside the plan's choice, a hold that ends, a visit that completes the
    /// event, starts a hold or may re-plan, an entry shape that is not a disc, or no action
    /// that meets both discs. Returns the step and the visit to report, if any; the engagement
    /// is then waiting if it was approaching, and stays as it is otherwise.
    #[inline(never)]
    pub(crate) fn lean_engaged(&self, x: Vec2, u_rl: Vec2) -> Option<(LeanStep, Option<Hit>)> {
        #[cfg(debug_assertions)]
        assert_eq!(self.lean_plan, LeanPlan::of(&self.plan, &self.regions, &self.entry, self.tail));
        let first = self.plan.first()?;
        let choice = first.choice;
        let chosen = self.lean_plan.first.get(choice)?;
        let centre = self.centres[chosen.region];
        if !chosen.shape.contains(centre, x) {
            return None;
        }
        let t = self.t;
        // An agent approaching that is now inside the plan's choice starts waiting there, as
        // `register` has it; from then on the step is the wait's.
        let (hit, until) = match self.engagement {
            // `register`: a hold goes on until its last step.
            Engagement::Holding { until } if t < until => (None, Some(until)),
            Engagement::Holding { .. } => return None,
            Engagement::Waiting | Engagement::Approach if t >= first.release => {
                // `register`: a periodic visit that `count_visit` declines without a search.
                if first.hold > 0 || !first.periodic || !self.count_plans_no_fewer(t) {
                    return None;
                }
                (Some(first.hit(choice, t)), None)
            }
            Engagement::Waiting | Engagement::Approach => (None, None),
        };
        // The engaged chain, at `t` or a step on with every distance grown by a step of both
        // targets' motion.
        let engaged = |t: i64, inflate: bool| match until {
            Some(until) => self.lean_chain_at::<HOLDING>(chosen, t, inflate, until),
            None => self.lean_chain_at::<WAITING>(chosen, t, inflate, 0),
        };
        // `choose_alternative` keeps the choice while engaged: the engaged chain's barrier.
        let (floor, reach) = engaged(t, false);
        let d = chosen.entry.signed_distance(centre, x);
        let barrier = floor.min(reach - d / self.closing);
        let action = match self.config.mode {
            Mode::None => {
                return Some((LeanStep { action: u_rl, barrier, feasible: true, choice }, hit));
            }
            Mode::Exact => tame(u_rl, self.config.u_max),
            Mode::CbfQp => return None,
        };
        let Shape::Disc { radius } = chosen.entry else { return None };
        let (cfg, v) = (&self.config, chosen.v_max);
        let stay = radius - cfg.d_max - v - cfg.margin;
        let none = f64::NEG_INFINITY;
        let kept = if engaged(t + 1, true).0 >= 0.0 { stay } else { none };
        let level = if until.is_some() {
            // Holding: only staying inside counts, no reach branch.
            none.max(kept)
        } else {
            let enter = if t + 1 >= first.release { stay } else { none };
            let (floor_a, reach_a) = self.lean_chain(chosen);
            self.lean_reach_level(chosen, radius, floor_a, reach_a).max(kept.max(enter))
        };
        // As in `lean_step`, with `first_event_level`'s fallback for an engaged agent.
        let (level, feasible) = if level > none { (level, true) } else { (stay, false) };
        let input = Disc { centre: Vec2::zeros(), radius: cfg.u_max };
        let disc = Disc { centre: centre - x, radius: level };
        let action = project_two(action, &input, &disc)?;
        Some((LeanStep { action, barrier, feasible, choice }, hit))
    }

    /// The chain's `floor` and `reach` while approaching the plan's first event in its
    /// alternative `first`, at `self.t`: the arithmetic of [`crate::plan::chain`] with the
    /// default lookahead, without the time derivatives and event indices only gradients read.
    #[inline]
    fn lean_chain(&self, first: &LeanRegion) -> (f64, f64) {
        self.lean_chain_at::<APPROACH>(first, self.t, false, 0)
    }

    /// [`lean_chain`](Self::lean_chain) at time `t`, with every pairwise distance grown by
    /// its two targets' speeds when `inflate` (`Lookahead::inflate`), for the engagement
    /// `ENGAGED` ([`APPROACH`], [`WAITING`]: it entered at the release and has no reach branch;
    /// [`HOLDING`] until `until`: the event has no slack of its own, only the rest of its hold).
    #[inline]
    fn lean_chain_at<const ENGAGED: u8>(
        &self,
        first: &LeanRegion,
        t: i64,
        inflate: bool,
        until: i64,
    ) -> (f64, f64) {
        let [e1, rest @ ..] = &self.lean_plan.events[..] else {
            return (f64::INFINITY, f64::INFINITY);
        };
        let s = 1.0 / self.closing;
        let tf = t as f64;
        // The earliest deadline from each event on (the general chain's `min` of `D_l - t`
        // over the same integers: the same value, since each difference is exact).
        let tau = |e: &LeanEvent| {
            let m = e.due - tf;
            if m > 0.0 { m } else { 0.0 }
        };
        let (mut floor, mut reach, mut dep_alpha, mut dep_beta, mut t_dep);
        if ENGAGED == HOLDING {
            let left = until as f64 - tf;
            (floor, reach) = (f64::INFINITY, f64::INFINITY);
            (dep_alpha, dep_beta, t_dep) = (left, f64::NEG_INFINITY, left);
        } else {
            let waiting = ENGAGED == WAITING;
            let d1 = e1.deadline - tf;
            let r1 = e1.release - tf;
            let wait1 = if e1.depart_at_deadline { d1 } else { f64::NEG_INFINITY };
            let alpha = if r1 > 0.0 { r1 } else { 0.0 };
            let tau_1 = tau(e1);
            let beta = if waiting { f64::NEG_INFINITY } else { s * first.v_max * tau_1 };
            (floor, reach) = (d1 - alpha, d1 - beta);
            let h = e1.hold;
            // An agent already waiting inside enters exactly at the release, else by a step
            // later.
            let late = if waiting { 0.0 } else { 1.0 };
            dep_alpha = if wait1 > alpha + late { wait1 + h } else { alpha + late + h };
            dep_beta = beta + late + h;
            t_dep = if waiting { dep_alpha } else { drift(tau_1.max(wait1), h) };
        }
        let (mut shape_p, mut cp, mut vp) = (&first.shape, self.centres[first.region], first.v_max);
        // No regions to avoid here (`lean_applies`), so no leg goes around one.
        for e in rest {
            let tau_j = tau(e);
            let (cj, vj) = (self.centres[e.at.region], e.at.v_max);
            let gap = sup_inf_value(shape_p, cp, &e.at.entry, cj);
            let gap = if inflate { gap + vp + vj } else { gap };
            let travel = s * (gap + vp * t_dep + vj * tau_j);
            let release = e.release - tf;
            let arrive = dep_alpha + travel;
            let alpha = if release > arrive { release } else { arrive };
            let beta = dep_beta + travel;
            let dj = e.deadline - tf;
            if dj - alpha < floor {
                floor = dj - alpha;
            }
            if dj - beta < reach {
                reach = dj - beta;
            }
            let wait = if e.depart_at_deadline { dj } else { f64::NEG_INFINITY };
            let h = e.hold;
            dep_alpha = if wait > alpha + 1.0 { wait + h } else { alpha + 1.0 + h };
            dep_beta = beta + 1.0 + h;
            t_dep = drift(tau_j.max(wait), h);
            (shape_p, cp, vp) = (&e.at.shape, cj, vj);
        }
        if let Some(tl) = &self.lean_plan.tail {
            let (f, r) = tl.close(tf, dep_alpha, dep_beta);
            floor = floor.min(f);
            reach = reach.min(r);
        }
        (floor, reach)
    }
}

/// A region as the common step reads it: its index, shapes and speed, copied out of the
/// region tables.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LeanRegion {
    region: usize,
    shape: Shape,
    entry: Shape,
    v_max: f64,
}

impl LeanRegion {
    fn new(r: usize, regions: &[Region], entry: &[Shape]) -> LeanRegion {
        LeanRegion { region: r, shape: regions[r].shape, entry: entry[r], v_max: regions[r].v_max }
    }
}

/// One event of the plan as the common step's chain reads it: its times converted to `f64`
/// once (each conversion exact where the plan's integers are, and the same rounding where
/// not, so the chain's arithmetic is unchanged) and the region the plan uses.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LeanEvent {
    deadline: f64,
    release: f64,
    hold: f64,
    /// The earliest deadline of this event and the ones after it.
    due: f64,
    depart_at_deadline: bool,
    /// The region the plan uses (for every event after the first; the first event's
    /// alternative is the step's choice, and this is region 0 there).
    at: LeanRegion,
}

/// The plan in the form the common step reads, rebuilt wherever the plan changes
/// (`Shield::set_plan`: a reset, a re-plan, a plan restored); the common step and
/// `choose_alternative` change only the first event's choice, which this form leaves out.
/// Builds with debug assertions check on every common step that it matches the plan.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LeanPlan {
    /// The events up to the plan's tail (all of them without one).
    events: Vec<LeanEvent>,
    /// The plan's tail, as `Shield::tail`.
    tail: Option<crate::plan::Tail>,
    /// The first event's alternatives, in order.
    first: Vec<LeanRegion>,
    /// The plan's earliest deadline (`i64::MAX` for an empty plan).
    due: i64,
}

impl Default for LeanPlan {
    /// The mirror of an empty plan.
    fn default() -> LeanPlan {
        LeanPlan { events: Vec::new(), tail: None, first: Vec::new(), due: i64::MAX }
    }
}

impl LeanPlan {
    /// Mirrors `plan` (with its regions' `regions` and `entry` shapes, and its `tail`), reusing
    /// the storage.
    pub(crate) fn rebuild(
        &mut self,
        plan: &[Event],
        regions: &[Region],
        entry: &[Shape],
        tail: Option<crate::plan::Tail>,
    ) {
        self.events.clear();
        let mut due = i64::MAX;
        let head = tail.map_or(plan.len(), |tl| tl.from.min(plan.len()));
        for (j, e) in plan.iter().enumerate().rev() {
            due = due.min(e.deadline);
            if j >= head {
                continue;
            }
            // The first event's region is the step's choice, among `first`.
            let r = if j == 0 { 0 } else { e.region() };
            self.events.push(LeanEvent {
                deadline: e.deadline as f64,
                release: e.release as f64,
                hold: e.hold as f64,
                due: due as f64,
                depart_at_deadline: e.depart_at_deadline,
                at: LeanRegion::new(r, regions, entry),
            });
        }
        self.events.reverse();
        self.tail = tail.filter(|tl| plan.len() > tl.from);
        self.first.clear();
        if let Some(e) = plan.first() {
            self.first.extend(e.regions.iter().map(|&r| LeanRegion::new(r, regions, entry)));
        }
        self.due = due;
    }

    /// A fresh mirror of `plan` (the debug check's reference).
    #[cfg(debug_assertions)]
    fn of(
        plan: &[Event],
        regions: &[Region],
        entry: &[Shape],
        tail: Option<crate::plan::Tail>,
    ) -> LeanPlan {
        let mut fresh = LeanPlan::default();
        fresh.rebuild(plan, regions, entry, tail);
        fresh
    }
}

/// `drift_time`'s value: how long the target being left may drift before the departure.
#[inline]
fn drift(time: f64, hold: f64) -> f64 {
    if time > 0.0 { time + hold } else { hold }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shield::{Config, Report, TargetState};

    fn disc(name: &str, r: f64, v: f64) -> Region {
        Region { name: name.into(), shape: Shape::Disc { radius: r }, v_max: v, envelope: None }
    }

    /// A small xorshift: uniform in [-1, 1).
    fn draw(state: &mut u64) -> f64 {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        (*state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    fn bits(r: &Report) -> impl PartialEq + std::fmt::Debug {
        (
            [r.action.x, r.action.y, r.u_cbf.x, r.u_cbf.y, r.barrier, r.slack].map(f64::to_bits),
            (r.intervened, r.feasible, r.event, r.hits.clone()),
        )
    }

    /// Closed-loop episodes with random actions (some far past `u_max`) and targets drifting
    /// at random within their speed bounds: at every step the shield with its common step
    /// and a copy without it give the same report and state to the bit, and the common step
    /// is taken on most steps (else the speed it is there for would be lost unnoticed).
    #[test]
    fn the_common_step_equals_the_general_one() {
        let both = [Mode::Exact, Mode::None];
        let boxed = |name: &str, hx: f64, hy: f64, v: f64| Region {
            name: name.into(),
            shape: Shape::Box { half: Vec2::new(hx, hy) },
            v_max: v,
            envelope: None,
        };
        let cases: Vec<(&str, Vec<Region>, &[Mode])> = vec![
            (
                "G[0,210] F[0,90] (charger1 | charger2)",
                vec![disc("charger1", 0.5, 0.03), disc("charger2", 0.5, 0.03)],
                &both,
            ),
            (
                "F[0,60] G[0,10] target1 & F[150,180] G[0,10] target2 & G[0,190] F[0,110] charger",
                vec![
                    disc("target1", 0.6, 0.01),
                    disc("target2", 0.6, 0.01),
                    disc("charger", 0.5, 0.015),
                ],
                &both,
            ),
            (
                "F[20,120] (a | b | c) & G[0,200] F[0,70] c",
                vec![disc("a", 0.4, 0.0), disc("b", 0.7, 0.02), disc("c", 0.5, 0.01)],
                &both,
            ),
            // Without a shield: a region to avoid and a box to visit, which the exact shield
            // leaves to its general path.
            (
                "G[0,240] !wall & G[0,200] F[0,60] (a | b) & F[100,140] G[0,5] b",
                vec![
                    disc("a", 0.5, 0.02),
                    boxed("b", 0.6, 0.4, 0.01),
                    boxed("wall", 0.3, 1.0, 0.0),
                ],
                &[Mode::None],
            ),
        ];
        let mut rng = 0x9E37_79B9_7F4A_7C15u64;
        // Common steps that break off a wait or a hold the agent has left, that start a wait,
        // and that wait or hold inside.
        let (mut broken, mut arrivals, mut waits, mut holds) = (0, 0, 0, 0);
        for (spec, regions, modes) in cases {
            let spec = stl::parse(spec).unwrap();
            for &mode in modes {
                let config = Config::new(0.2, 0.04).with_mode(mode);
                let mut shield = Shield::new(&spec, regions.clone(), config).unwrap();
                assert!(shield.lean, "{spec} takes the common step");
                let (mut steps, mut lean) = (0, 0);
                for episode in 0..6 {
                    let mut centres: Vec<Vec2> = (0..regions.len())
                        .map(|k| Vec2::new(2.0 + 3.0 * k as f64, 6.0 - 2.0 * k as f64))
                        .collect();
                    let mut x = centres[0] + Vec2::new(0.8 * draw(&mut rng), 0.8 * draw(&mut rng));
                    shield.reset(x, &centres, 0).unwrap();
                    let mut report = Report::default();
                    for t in 0..250 {
                        let scale = if t % 37 == 0 { 1e3 } else { 0.3 };
                        let u = Vec2::new(scale * draw(&mut rng), scale * draw(&mut rng));
                        let moves: Vec<Vec2> = regions
                            .iter()
                            .map(|r| Vec2::new(draw(&mut rng), draw(&mut rng)) * (0.7 * r.v_max))
                            .collect();
                        let targets: Vec<TargetState> = centres
                            .iter()
                            .zip(&moves)
                            .map(|(&position, &velocity)| TargetState { position, velocity })
                            .collect();
                        let mut general = shield.clone();
                        general.lean = false;
                        let mut expected = Report::default();
                        general.filter_into(x, u, &targets, t, &mut expected).unwrap();
                        // The common step's inputs, in the shield's frame.
                        shield.t = t;
                        let f = shield.frame;
                        for (c, &w) in shield.centres.iter_mut().zip(&centres) {
                            *c = f.point(w);
                        }
                        let (xf, uf) = (f.point(x), f.vector(tame(u, shield.given.0.u_max)));
                        let taken = shield.lean_step(xf, uf).is_some();
                        lean += usize::from(taken);
                        if !taken && shield.lean_engaged(xf, uf).is_some() {
                            match shield.engagement {
                                Engagement::Approach => arrivals += 1,
                                Engagement::Waiting => waits += 1,
                                Engagement::Holding { .. } => holds += 1,
                            }
                        }
                        broken += usize::from(taken && shield.engagement != Engagement::Approach);
                        shield.filter_into(x, u, &targets, t, &mut report).unwrap();
                        assert_eq!(bits(&report), bits(&expected), "episode {episode}, t = {t}");
                        assert_eq!(shield.plan, general.plan);
                        assert_eq!(shield.engagement, general.engagement);
                        assert_eq!(shield.progress, general.progress);
                        let d = Vec2::new(draw(&mut rng), draw(&mut rng)) * 0.03;
                        x += report.action.map(|c| c.clamp(-0.14, 0.14)) + d;
                        for (c, m) in centres.iter_mut().zip(&moves) {
                            *c += m;
                        }
                        steps += 1;
                    }
                }
                assert!(2 * lean > steps, "{spec}, {mode:?}: the common step in {lean} of {steps}");
            }
        }
        assert!(broken > 0, "no common step broke off a wait or a hold");
        assert!(arrivals > 0, "no common step started a wait");
        assert!(waits > 0, "no common step waited inside a region");
        assert!(holds > 0, "no common step held inside a region");
    }
}
