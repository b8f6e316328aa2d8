//! The sequential barrier: gradients against finite differences, the key property (moving
//! straight at the first target never lowers it), and Theorem 1 for the CBF-QP.

mod common;

use common::Lcg;
use proptest::prelude::*;
use shield::plan::{Lookahead, World, barrier_gradient, chain_at};
use shield::qp::{Constraint, closed_form};
use shield::{Engagement, Event, Region, Shape, Vec2};

const U_MAX: f64 = 0.2;
const D_MAX: f64 = 0.04;
const CLOSING: f64 = U_MAX - D_MAX;

/// A random instance: regions (discs and boxes), a plan over them, centres, an agent, a time.
struct Instance {
    /// The shapes the chain aims at (the regions' own here).
    entry: Vec<shield::Shape>,
    regions: Vec<Region>,
    events: Vec<Event>,
    centres: Vec<Vec2>,
    x: Vec2,
    t: f64,
    engagement: Engagement,
}

fn instance(seed: u64, boxes: bool) -> Instance {
    let mut rng = Lcg(seed);
    let nr = 1 + (rng.next() * 4.0) as usize;
    let regions: Vec<Region> = (0..nr)
        .map(|k| Region {
            name: format!("r{k}"),
            shape: if boxes && rng.next() < 0.4 {
                Shape::Box { half: Vec2::new(0.2 + 0.6 * rng.next(), 0.2 + 0.6 * rng.next()) }
            } else {
                Shape::Disc { radius: 0.2 + 0.8 * rng.next() }
            },
            v_max: 0.05 * rng.next(),
            envelope: None,
        })
        .collect();
    let centres: Vec<Vec2> =
        (0..nr).map(|_| Vec2::new(10.0 * rng.next(), 10.0 * rng.next())).collect();
    let ne = 1 + (rng.next() * 4.0) as usize;
    let mut deadline = 0i64;
    let events = (0..ne)
        .map(|k| {
            deadline += 20 + (rng.next() * 80.0) as i64;
            let nalt = 1 + (rng.next() * 2.0) as usize;
            let regions: Vec<usize> =
                (0..nalt).map(|_| (rng.next() * nr as f64) as usize).collect();
            Event {
                task: k,
                choice: (rng.next() * nalt as f64) as usize,
                regions: regions.into(),
                release: if rng.next() < 0.3 {
                    deadline - 10 - (rng.next() * 20.0) as i64
                } else {
                    0
                },
                deadline,
                hold: if rng.next() < 0.3 { (rng.next() * 10.0) as i64 } else { 0 },
                depart_at_deadline: rng.next() < 0.3,
                periodic: false,
            }
        })
        .collect::<Vec<_>>();
    let x = Vec2::new(10.0 * rng.next(), 10.0 * rng.next());
    let t = rng.next() * 15.0;
    let engagement = match (rng.next() * 3.0) as u32 {
        0 if events[0].hold > 0 => Engagement::Holding { until: 15 + (rng.next() * 5.0) as i64 },
        1 => Engagement::Waiting,
        _ => Engagement::Approach,
    };
    let entry = regions.iter().map(|r| r.shape).collect();
    Instance { regions, entry, events, centres, x, t, engagement }
}

fn value(i: &Instance, x: Vec2, centres: &[Vec2], t: f64) -> f64 {
    let world = World::new(&i.regions, centres, CLOSING, &i.entry);
    let c = chain_at(&i.events, &world, t, i.engagement, Lookahead::default());
    let r = i.events[0].region();
    c.barrier(i.regions[r].shape.signed_distance(centres[r], x), CLOSING)
}

/// Central difference, or `None` where the function has a kink within the step.
fn central(f: impl Fn(f64) -> f64) -> Option<f64> {
    let h = 1e-6;
    let d1 = (f(h) - f(-h)) / (2.0 * h);
    let d2 = (f(h / 4.0) - f(-h / 4.0)) / (h / 2.0);
    ((d1 - d2).abs() <= 1e-7 * (1.0 + d1.abs())).then_some(d1)
}

/// Gradients against central differences on 5,000 random states (plans of 1-4 events over
/// discs and boxes, holds, waits, departures at deadlines, every engagement). A check is skipped
/// where the barrier has a kink within the difference step (two step sizes disagree); at most
/// 5 % may be.
#[test]
fn gradients_match_central_differences() {
    let (mut checked, mut skipped) = (0usize, 0usize);
    for seed in 0..5000u64 {
        let i = instance(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15), true);
        let world = World::new(&i.regions, &i.centres, CLOSING, &i.entry);
        let g = barrier_gradient(&i.events, &world, i.x, i.t, i.engagement);
        let v = value(&i, i.x, &i.centres, i.t);
        if !v.is_finite() {
            continue;
        }
        assert!(
            (g.value - v).abs() <= 1e-12 * (1.0 + v.abs()),
            "seed {seed}: value {} vs {v}",
            g.value
        );
        let mut checks = Vec::new();
        for axis in 0..2 {
            let e = if axis == 0 { Vec2::new(1.0, 0.0) } else { Vec2::new(0.0, 1.0) };
            checks.push((central(|h| value(&i, i.x + e * h, &i.centres, i.t)), g.dx.dot(&e), "x"));
            for k in 0..i.centres.len() {
                let fd = central(|h| {
                    let mut c = i.centres.clone();
                    c[k] += e * h;
                    value(&i, i.x, &c, i.t)
                });
                checks.push((fd, g.dc[k].dot(&e), "centre"));
            }
        }
        checks.push((central(|h| value(&i, i.x, &i.centres, i.t + h)), g.dt, "t"));
        for (fd, analytic, what) in checks {
            match fd {
                Some(fd) => {
                    checked += 1;
                    assert!(
                        (fd - analytic).abs() <= 1e-6,
                        "seed {seed}: d/d{what}: finite difference {fd} vs {analytic}"
                    );
                }
                None => skipped += 1,
            }
        }
    }
    assert!(skipped * 20 <= checked, "{skipped} of {} checks skipped at kinks", checked + skipped);
    assert!(checked > 30_000, "only {checked} checks");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

    /// `docs/DESIGN.md` §3.4, key property: heading straight for the first target at full
    /// speed, under the worst disturbance and the worst target motion, never lowers the barrier
    /// (one step on).
    #[test]
    fn moving_straight_at_the_first_target_never_lowers_the_barrier(seed in any::<u64>()) {
        let mut i = instance(seed, false);
        i.engagement = Engagement::Approach;
        i.t = i.t.floor();
        let r = i.events[0].region();
        let b0 = value(&i, i.x, &i.centres, i.t);
        let to = i.centres[r] - i.x;
        let dist = to.norm();
        prop_assume!(dist > U_MAX + 1.0); // not inside, no overshoot
        let dir = to / dist;
        // Worst case: pushed back, target 1 flees, and every pairwise distance grows by both
        // speeds (the inflated chain, on the current centres).
        let x1 = i.x + dir * (U_MAX - D_MAX);
        let mut c1 = i.centres.clone();
        c1[r] += dir * i.regions[r].v_max;
        let world = World::new(&i.regions, &i.centres, CLOSING, &i.entry);
        let c = chain_at(&i.events, &world, i.t + 1.0, Engagement::Approach, Lookahead { inflate: true, later_deadline: None });
        let b1 = c.barrier(i.regions[r].shape.signed_distance(c1[r], x1), CLOSING);
        let world0 = World::new(&i.regions, &i.centres, CLOSING, &i.entry);
        prop_assert!(b1 >= b0 - 1e-9, "barrier fell from {} to {}: {:?}\n{:?}\n{:?}", b0, b1, i.events, chain_at(&i.events, &world0, i.t, Engagement::Approach, Lookahead::default()), c);
    }
}

/// Theorem 1: with `alpha(b) = gamma b`, the CBF-QP keeps `b >= -eps_max / gamma` along
/// trajectories of `x' = u + d`. Simulated in continuous time (step `dt`, a hundredth of a
/// sample), with random plans, starts, disturbances and target velocities; the tolerance covers
/// the time discretisation.
#[test]
fn theorem_1_bounds_the_barrier_from_below() {
    let gamma = 0.5;
    let k = 1e4;
    let dt = 0.01;
    let mut worst_margin = f64::INFINITY;
    let mut slack_episodes = 0;
    let mut feasible_starts = 0;
    for seed in 0..1000u64 {
        let mut i = instance(seed * 7919 + 3, true);
        i.engagement = Engagement::Approach;
        for e in &mut i.events {
            e.hold = 0;
        }
        if value(&i, i.x, &i.centres, 0.0) < 0.0 {
            continue; // Theorem 1 starts from b(x0, 0) >= 0
        }
        feasible_starts += 1;
        let mut rng = Lcg(seed);
        let velocities: Vec<Vec2> = i.regions.iter().map(|r| rng.disc(r.v_max)).collect();
        let mut x = i.x;
        let mut centres = i.centres.clone();
        let mut t = 0.0;
        let mut eps_max: f64 = 0.0;
        let mut d = Vec2::zeros();
        let mut u_rl = Vec2::zeros();
        let end = (i.events[0].deadline as f64).min(30.0);
        let mut step = 0;
        while t < end {
            if step % 100 == 0 {
                d = rng.disc(D_MAX);
                u_rl = rng.disc(U_MAX);
            }
            let world = World::new(&i.regions, &centres, CLOSING, &i.entry);
            let g = barrier_gradient(&i.events, &world, x, t, Engagement::Approach);
            if g.value < -eps_max / gamma {
                worst_margin = worst_margin.min(g.value + eps_max / gamma);
            }
            let drift: f64 =
                g.dc.iter().zip(&velocities).map(|(a, v)| a.dot(v)).sum::<f64>() + g.dt;
            let beta = -(g.dx.dot(&u_rl) + drift - g.dx.norm() * D_MAX + gamma * g.value);
            let sol = closed_form(u_rl, U_MAX, k, &Constraint { a: g.dx, beta });
            eps_max = eps_max.max(sol.eps);
            x += (u_rl + sol.u + d) * dt;
            for (c, v) in centres.iter_mut().zip(&velocities) {
                *c += v * dt;
            }
            t += dt;
            step += 1;
            // Stop at the first event's region: a visit would change the plan.
            let r = i.events[0].region();
            if i.regions[r].shape.contains(centres[r], x) {
                break;
            }
        }
        if eps_max > 0.0 {
            slack_episodes += 1;
        }
    }
    assert!(feasible_starts >= 100, "only {feasible_starts} feasible starts");
    assert!(worst_margin >= -0.02, "b fell below -eps_max/gamma by {}", -worst_margin);
    println!(
        "theorem 1: {feasible_starts} feasible starts, {slack_episodes} used slack, worst margin {worst_margin}"
    );
    assert!(
        slack_episodes >= 10,
        "only {slack_episodes} episodes needed slack: the bound was not exercised"
    );
}
