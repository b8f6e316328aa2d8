//! The exact shield (`Mode::Exact`, `docs/exact-shield.md`): the requirements on the next
//! action as exact sets, and the closest allowed action to the learner's.
//!
//! With `rho_R = d_max + v_R + margin` for a region `R` (how far the disturbance and the
//! region's own move can shift the agent relative to it in one step), every requirement on
//! `x_{t+1}` for every allowed disturbance and region move is a requirement on `x + u`:
//!
//! | requirement | set of `u` |
//! |---|---|
//! | the input bound | `|u| <= u_max` |
//! | the first event (barrier `>= 0` at `t + 1`, or a sure entry) | `sd_P(x + u) <= level` |
//! | hold, wait, keep inside `K` | `sd_K(x + u) <= -rho_K` |
//! | avoid `A` | `sd_A(x + u) >= rho_A` |
//!
//! where `sd` is a region's signed distance: each is a disc, a box or a rounded box (or its
//! complement), never an approximation, and [`sets::project`] finds the nearest allowed action.

pub mod sets;

use smallvec::SmallVec;

pub use sets::{Constraint, Disc, Rounded, project, project_two};

use crate::geometry::{Shape, Vec2, max_abs};
use crate::plan::{Chain, Engagement, Lookahead};
use crate::shield::Shield;

/// A requirement `sd_R(x + u) <= value - base` on a region of the given shape, kept in the form
/// `base + ...` where `base` is a disc's radius (so that a disc's set is computed as the disc
/// radius it always was) and 0 for a box (whose set is its signed-distance level).
fn base(shape: &Shape) -> f64 {
    match *shape {
        Shape::Disc { radius } => radius,
        Shape::Box { .. } | Shape::Rounded { .. } => 0.0,
    }
}

/// The set `sd_R(y) <= value - base(shape)` around `centre`, as [`base`] describes it; `None`
/// when it is empty.
fn level_set(shape: &Shape, centre: Vec2, value: f64) -> Option<Rounded> {
    match *shape {
        Shape::Disc { .. } => (value >= 0.0).then(|| Rounded::disc(centre, value)),
        Shape::Box { .. } | Shape::Rounded { .. } => Rounded::level_set(shape, centre, value),
    }
}

impl Shield {
    /// The exact shield: the closest action to `u_rl` such that, for every disturbance and
    /// region move within the bounds, the barrier is non-negative at `t + 1` (or the first
    /// event is surely entered) and every hold, keep and avoid holds at `t + 1`. Returns the
    /// action, the slack (0) and whether the requirements could all be met; when they cannot,
    /// the action closes in on the first event's region at full speed.
    #[inline]
    pub(crate) fn exact(
        &self,
        x: Vec2,
        u_rl: Vec2,
        chain_now: Option<&Chain>,
    ) -> (Vec2, f64, bool) {
        if self.avoid.is_some() {
            return self.exact_routed(x, u_rl, chain_now);
        }
        let cfg = &self.config;
        let input = Disc { centre: Vec2::zeros(), radius: cfg.u_max };
        let mut feasible = true;
        // The first event's requirement: its region, centre in action space and level.
        let first = self.plan.first().map(|first| {
            let r = first.region();
            let region = &self.regions[r];
            let (value, ok) =
                self.first_event_level(region, &self.entry[r], first.release, chain_now);
            feasible &= ok;
            (self.entry[r], self.centres[r] - x, value)
        });
        let mut keeps = self.keep_constraints(self.t + 1).peekable();
        if !self.has_keeps || keeps.peek().is_none() {
            // The common case: the input disc and at most the first event's disc, in closed form.
            match first {
                None => return (project_two(u_rl, &input, &input).unwrap_or(u_rl), 0.0, feasible),
                Some((Shape::Disc { .. }, centre, radius)) => {
                    let disc = Disc { centre, radius };
                    return match project_two(u_rl, &input, &disc) {
                        Some(u) => (u, 0.0, feasible),
                        None => (self.fallback(x), 0.0, false),
                    };
                }
                Some(_) => {}
            }
        }
        let mut constraints: SmallVec<[Constraint; 8]> = SmallVec::new();
        constraints.push(Constraint::Within(Rounded::disc(Vec2::zeros(), cfg.u_max)));
        if let Some((shape, centre, value)) = first {
            match level_set(&shape, centre, value) {
                Some(s) => constraints.push(Constraint::Within(s)),
                None => return (self.fallback(x), 0.0, false),
            }
        }
        for (region, inside) in keeps {
            match self.keep_set(region, inside, x) {
                Ok(set) => constraints.extend(set),
                Err(()) => return (self.fallback(x), 0.0, false),
            }
        }
        match project(u_rl, &constraints) {
            Some(u) => (u, 0.0, feasible),
            None => (self.fallback(x), 0.0, false),
        }
    }

    /// The first event's requirement at `t + 1`, in the form of [`base`]: the level of the
    /// barrier's reach branch (which bounds the first leg's distance), and of the exact sets
    /// that also do (a sure entry once released, after which the barrier is at least the
    /// current floor; staying inside while holding or waiting). The union of both is allowed;
    /// a level that cannot be met is `-inf`.
    #[inline(always)]
    fn first_event_levels(
        &self,
        region: &crate::task::Region,
        entry: &Shape,
        release: i64,
        chain_now: Option<&Chain>,
    ) -> (f64, f64) {
        let cfg = &self.config;
        let world = self.world();
        let next = self.t + 1;
        let look = Lookahead { inflate: true, later_deadline: None };
        let radius = base(entry);
        // Inside the region at t+1 whatever the disturbance and the region's move.
        let stay = radius - cfg.d_max - region.v_max - cfg.margin;
        let none = f64::NEG_INFINITY;
        let enter = if next >= release { stay } else { none };
        let reach = |computed: &mut Option<Chain>| {
            // One step on, in the worst case, every pairwise travel term stays the same
            // (distances grow by both speeds, drift bounds shrink by as much) and the first
            // target may flee by v_1: so reach(t+1) = reach(t) - 1 + v_1 / kappa exactly (kappa
            // the closing speed, `World::closing`), and floor(t+1) lies in
            // [floor(t) - 1, floor(t)]. Only that band needs the chain evaluated again.
            let now = match chain_now {
                Some(c) if self.engagement == Engagement::Approach => c,
                _ => computed.insert(self.plan_chain(
                    &world,
                    self.t,
                    Engagement::Approach,
                    Lookahead::default(),
                )),
            };
            let (floor_ok, reach) = if now.floor >= 1.0 {
                (true, now.reach - 1.0 + region.v_max / world.closing)
            } else if now.floor < 0.0 {
                (false, now.reach)
            } else {
                let ch = self.plan_chain(&world, next, Engagement::Approach, look);
                (ch.floor >= 0.0, ch.reach)
            };
            if floor_ok {
                radius + reach * world.closing - region.v_max - cfg.d_max - cfg.margin
            } else {
                none
            }
        };
        match self.engagement {
            Engagement::Holding { until } => {
                let ok =
                    self.plan_chain(&world, next, Engagement::Holding { until }, look).floor >= 0.0;
                (none, if ok { stay } else { none })
            }
            Engagement::Waiting => {
                let ok = self.plan_chain(&world, next, Engagement::Waiting, look).floor >= 0.0;
                let wait = if ok { stay } else { none };
                (reach(&mut None), wait.max(enter))
            }
            Engagement::Approach => {
                let reach = reach(&mut None);
                // Before the release a sure entry starts a wait (`register`), whose chain
                // enters at the release: allowed where its floor a step on stays
                // non-negative. The reach branch alone cannot always be met there: toward a
                // box's corner the depth inside its entry shape grows more slowly than the
                // step (`docs/exact-shield.md`, "Boxes"). Only asked where it adds to the
                // reach branch's set.
                let wait = if next < release
                    && reach < stay
                    && self.plan_chain(&world, next, Engagement::Waiting, look).floor >= 0.0
                {
                    stay
                } else {
                    none
                };
                (reach, enter.max(wait))
            }
        }
    }

    /// [`first_event_levels`](Self::first_event_levels) as one level (the sets are nested
    /// without regions to avoid) and whether it could be met; when it cannot, the level to
    /// close in on (or hold) as best the agent can.
    #[inline]
    fn first_event_level(
        &self,
        region: &crate::task::Region,
        entry: &Shape,
        release: i64,
        chain_now: Option<&Chain>,
    ) -> (f64, bool) {
        let (reach, exact) = self.first_event_levels(region, entry, release, chain_now);
        let level = reach.max(exact);
        if level > f64::NEG_INFINITY {
            (level, true)
        } else if self.engagement == Engagement::Approach {
            // Infeasible whatever the agent does: keep closing in (or holding) as best it can.
            (base(entry), false)
        } else {
            let cfg = &self.config;
            (base(entry) - cfg.d_max - region.v_max - cfg.margin, false)
        }
    }

    /// [`exact`](Self::exact) around regions to avoid in a specification with visits
    /// (`docs/exact-shield.md`, "Regions to avoid with visits"). The first leg's distance is the route's `D`
    /// around the octagons, so the reach branch asks for `D(x + u) <= s`. That set is not made
    /// of arcs and segments; the shield takes a union of pieces inside it, each the nearest
    /// allowed action in:
    ///
    /// - the exact sets of a sure entry or a stay, as without regions to avoid (the octagons
    ///   are kept away from every region to visit);
    /// - where no octagon comes within a step of the straight way to the target, the level set
    ///   `sd(x + u) <= s` itself (every point a step away sees its nearest point of the target,
    ///   so `D = sd` there);
    /// - else, for each corner `w` of the route from the point `y` that gives `M(x)`, the disc
    ///   `|x + u - w| <= s - D(w)` cut by half-planes that keep every octagon off the way from
    ///   `x + u` to `w`;
    /// - the point a step along that route from `y`, the action of the proof.
    ///
    /// The last is always allowed when the barrier is non-negative (the proof), so the union is
    /// never empty then; the answer is the nearest of the pieces' nearest actions.
    #[inline(never)]
    fn exact_routed(&self, x: Vec2, u_rl: Vec2, chain_now: Option<&Chain>) -> (Vec2, f64, bool) {
        use crate::route::{Goal, witness};
        let cfg = &self.config;
        let Some(avoid) = self.avoid.as_ref() else { return (u_rl, 0.0, false) };
        let zones = &avoid.zones;
        let tol = 1e-12 * (1.0 + max_abs(x));
        // The sets to be inside: the input disc and the regions kept (the octagons keep the
        // agent out of the regions to avoid).
        let mut within: SmallVec<[Rounded; 4]> = SmallVec::new();
        within.push(Rounded::disc(Vec2::zeros(), cfg.u_max));
        for (region, inside) in self.keep_constraints(self.t + 1) {
            if !inside {
                continue;
            }
            match self.keep_set(region, true, x) {
                Ok(Some(Constraint::Within(s))) => within.push(s),
                _ => return (self.fallback(x), 0.0, false),
            }
        }
        let common_sets = |within: &[Rounded]| {
            let mut common: SmallVec<[Constraint; 8]> =
                within.iter().map(|s| Constraint::Within(*s)).collect();
            for poly in &zones.polygons {
                if poly.near(x, x, cfg.u_max + avoid.ball) {
                    common.push(Constraint::OutsidePolygon(Box::new(poly.translated(-x))));
                }
            }
            common
        };
        let Some(first) = self.plan.first() else {
            // Nothing left to visit: the learner's action as it is when it keeps every set with
            // room to spare for rounding (then the projection below would return it too).
            let z = x + u_rl;
            if within.iter().all(|s| s.excess(u_rl) <= 0.0)
                && zones.polygons.iter().all(|q| q.depth(z) > tol)
            {
                return (u_rl, 0.0, true);
            }
            return match project(u_rl, &common_sets(&within)) {
                Some(u) => (u, 0.0, true),
                None => (self.fallback(x), 0.0, false),
            };
        };
        let r = first.region();
        let entry = self.entry[r];
        let centre = self.centres[r];
        let (reach, exact) =
            self.first_event_levels(&self.regions[r], &entry, first.release, chain_now);
        let none = f64::NEG_INFINITY;
        let (reach, exact) = ((reach > none).then_some(reach), (exact > none).then_some(exact));
        let goal = Goal { shape: entry, centre };
        // The learner's action as it is, when it meets every requirement (the usual step, which
        // needs no piece): in the exact set, or, from the point the first leg is measured from,
        // its route's length plus a free straight step to x + u_rl bounds D there.
        let z = x + u_rl;
        if within.iter().all(|s| s.excess(u_rl) <= tol) && zones.outside(z, tol) {
            let in_exact = exact
                .and_then(|l| level_set(&entry, centre - x, l))
                .is_some_and(|set| set.excess(u_rl) <= 0.0);
            let in_reach = || {
                let allowed = reach? - base(&entry) - avoid.slack;
                let (_, y, length) = zones.start_point(x, &goal)?;
                Some(length + (z - y).norm() <= allowed && zones.clear(y, z))
            };
            if in_exact || in_reach() == Some(true) {
                return (u_rl, 0.0, true);
            }
        }
        // Every piece below keeps out of the octagons by itself when the proof's room holds
        // (the sure entry and the straight way lie farther than a step from every octagon, and
        // a corner's piece is cut by half-planes off every octagon near the way to it); only a
        // best-effort run, where octagons may crowd, needs them as constraints too.
        let mut common = if self.limitations().is_empty() {
            within.iter().map(|s| Constraint::Within(*s)).collect()
        } else {
            common_sets(&within)
        };
        let mut best: Option<(f64, Vec2)> = None;
        let mut consider = |u: Vec2| {
            let d = (u - u_rl).norm_squared();
            if best.is_none_or(|(b, _)| d < b) {
                best = Some((d, u));
            }
        };
        let n_common = common.len();
        let mut with = |extra: &mut dyn Iterator<Item = Constraint>| {
            common.truncate(n_common);
            common.extend(extra);
            let u = project(u_rl, &common);
            common.truncate(n_common);
            u
        };
        // Where no octagon comes within a step of the straight way to the target, the reach
        // branch's set is a level set of the entry shape like the exact one: the two are
        // nested and one projection onto the larger does.
        let straight = reach.is_some() && {
            let (p, _) = goal.nearest(x);
            !zones.polygons.iter().any(|q| q.near(x, p, cfg.u_max + tol))
        };
        // (In the form of `base`: the allowed D, `level - base - slack`, plus `base`.)
        let reach_level = reach.map(|level| base(&entry) + (level - base(&entry) - avoid.slack));
        let exact_level = match (straight, exact, reach_level) {
            (true, Some(a), Some(b)) => Some(a.max(b)),
            (true, None, b) => b,
            (_, a, _) => a,
        };
        if let Some(level) = exact_level
            && let Some(set) = level_set(&entry, centre - x, level)
            && let Some(u) = with(&mut std::iter::once(Constraint::Within(set)))
        {
            consider(u);
        }
        let mut toward = None;
        if let Some(level) = reach.filter(|_| !straight) {
            let allowed = level - base(&entry) - avoid.slack;
            if let Some((_, y, route)) = zones.start(x, &goal) {
                let mut from = y;
                let mut walked = 0.0;
                for &w in &route.points {
                    let leg = (w - from).norm();
                    let radius = allowed - (route.length - walked - leg);
                    if radius >= 0.0 {
                        let mut piece: SmallVec<[Constraint; 4]> = SmallVec::new();
                        piece.push(Constraint::Within(Rounded::disc(w - x, radius)));
                        let mut ok = true;
                        for q in &zones.polygons {
                            if q.near(x, w, cfg.u_max + tol) {
                                match q.separating(from, w) {
                                    Some((n, o)) => piece.push(Constraint::Below {
                                        normal: n,
                                        offset: o - n.dot(&x),
                                    }),
                                    None => ok = false,
                                }
                            }
                        }
                        if ok && let Some(u) = with(&mut piece.into_iter()) {
                            consider(u);
                        }
                    }
                    walked += leg;
                    from = w;
                    if walked > cfg.u_max + avoid.ball {
                        break;
                    }
                }
                let z = witness(y, &route, cfg.u_max - (y - x).norm(), &goal);
                toward = Some(z - x);
                // The proof's action meets every requirement: it walks `u_max - |y - x|` of the
                // route, which bounds D there (debug builds check its own route too).
                let rest = (route.length - (cfg.u_max - (y - x).norm())).max(0.0);
                let meets = common.iter().all(|c| c.violation(z - x) <= tol)
                    && rest <= allowed + tol
                    && (!cfg!(debug_assertions)
                        || zones.route(z, &goal).is_some_and(|rt| rt.length <= allowed + tol));
                if meets {
                    consider(z - x);
                }
            }
        }
        // Every piece meets the first event's requirement, so an action found is feasible.
        match best {
            Some((_, u)) => (u, 0.0, true),
            None => (toward.unwrap_or_else(|| self.fallback(x)), 0.0, false),
        }
    }

    /// The actions that keep the agent at `x` inside `region` (`inside`) or out of it at
    /// `t + 1`, whatever the disturbance and the region's move: `Ok(None)` when every action
    /// does, `Err(())` when none does.
    fn keep_set(&self, region: usize, inside: bool, x: Vec2) -> Result<Option<Constraint>, ()> {
        let cfg = &self.config;
        let reg = &self.regions[region];
        let grow = cfg.d_max + reg.v_max + cfg.margin;
        let centre = self.centres[region] - x;
        let b = base(&reg.shape);
        if inside {
            level_set(&reg.shape, centre, b - grow).map(|s| Some(Constraint::Within(s))).ok_or(())
        } else {
            Ok(level_set(&reg.shape, centre, b + grow).map(Constraint::Outside))
        }
    }

    /// The action when no action meets every requirement: the nearest to [`Self::heading`]
    /// that still keeps every region to keep and out of every region to avoid at `t + 1`
    /// (a missed deadline is then all that goes wrong), else the heading itself.
    fn fallback(&self, x: Vec2) -> Vec2 {
        let heading = self.heading(x);
        let cfg = &self.config;
        let mut safety: SmallVec<[Constraint; 8]> = SmallVec::new();
        safety.push(Constraint::Within(Rounded::disc(Vec2::zeros(), cfg.u_max)));
        for (region, inside) in self.keep_constraints(self.t + 1) {
            // In route mode the octagons below keep the regions to avoid out.
            if !inside && self.avoid.is_some() {
                continue;
            }
            match self.keep_set(region, inside, x) {
                Ok(set) => safety.extend(set),
                Err(()) => return heading,
            }
        }
        if let Some(avoid) = &self.avoid {
            for poly in &avoid.zones.polygons {
                if poly.near(x, x, cfg.u_max + avoid.ball) {
                    safety.push(Constraint::OutsidePolygon(Box::new(poly.translated(-x))));
                }
            }
        }
        project(heading, &safety).unwrap_or(heading)
    }

    /// The proof's witness for the first event (`docs/exact-shield.md`): straight at full
    /// speed toward the nearest point of its region shrunk by the clearance (a box's entry
    /// shape is that core grown back round, so this is the way into it too), stopping there;
    /// else toward the first region to keep, or away from the nearest region to avoid.
    fn heading(&self, x: Vec2) -> Vec2 {
        let u_max = self.config.u_max;
        let toward = |d: Vec2| {
            let n = d.norm();
            if n > 0.0 { d * (u_max.min(n) / n) } else { Vec2::zeros() }
        };
        if let Some(first) = self.plan.first() {
            let r = first.region();
            let (region, c) = (&self.regions[r], self.centres[r]);
            let rho = crate::guarantee::clearance(&self.config, region);
            let aim = Rounded::level_set(&region.shape, c, -rho).map_or(c, |core| core.nearest(x));
            return toward(aim - x);
        }
        let keeps: SmallVec<[(usize, bool); 4]> = self.keep_constraints(self.t + 1).collect();
        if let Some(&(r, _)) = keeps.iter().find(|&&(_, inside)| inside) {
            return toward(self.centres[r] - x);
        }
        let nearest = keeps
            .iter()
            .map(|&(r, _)| (self.regions[r].shape.signed_distance(self.centres[r], x), r))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        match nearest {
            Some((_, r)) => {
                let away = x - self.centres[r];
                if away.norm() > 0.0 { away * (u_max / away.norm()) } else { Vec2::new(u_max, 0.0) }
            }
            None => Vec2::zeros(),
        }
    }
}
