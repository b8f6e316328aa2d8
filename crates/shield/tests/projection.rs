//! The exact shield's projection against brute force: on random intersections of up to six
//! constraints (inside and outside discs, boxes and rounded boxes, half-planes), the enumerated
//! answer is never outside the set and is as near to the learner's action as the best point a
//! dense search of every boundary finds, to 1e-9.

mod common;

use common::Lcg;
use shield::Vec2;
use shield::exact::{Constraint, Disc, Rounded, project, project_two};
use shield::route::Polygon;

/// A point of the boundary of `s` at perimeter fraction `f` in [0, 1): a walk along its edges
/// and corner arcs, written independently of the projection's pieces.
fn walk(s: &Rounded, f: f64) -> Vec2 {
    let (h, r) = (s.half, s.radius);
    let q = std::f64::consts::FRAC_PI_2 * r;
    let legs = [2.0 * h.y, q, 2.0 * h.x, q, 2.0 * h.y, q, 2.0 * h.x, q];
    let total: f64 = legs.iter().sum();
    let mut rest = f.rem_euclid(1.0) * total;
    for (k, len) in legs.iter().enumerate() {
        if rest <= *len || k == 7 {
            let t = if *len > 0.0 { (rest / len).min(1.0) } else { 0.0 };
            let arc = |cx: f64, cy: f64, a0: f64| {
                let a = a0 + t * std::f64::consts::FRAC_PI_2;
                Vec2::new(cx + r * a.cos(), cy + r * a.sin())
            };
            let p = match k {
                0 => Vec2::new(h.x + r, -h.y + t * 2.0 * h.y),
                1 => arc(h.x, h.y, 0.0),
                2 => Vec2::new(h.x - t * 2.0 * h.x, h.y + r),
                3 => arc(-h.x, h.y, std::f64::consts::FRAC_PI_2),
                4 => Vec2::new(-h.x - r, h.y - t * 2.0 * h.y),
                5 => arc(-h.x, -h.y, std::f64::consts::PI),
                6 => Vec2::new(-h.x + t * 2.0 * h.x, -h.y - r),
                _ => arc(h.x, -h.y, 1.5 * std::f64::consts::PI),
            };
            return s.centre + p;
        }
        rest -= len;
    }
    unreachable!()
}

/// A point of constraint `c`'s boundary at parameter `f` (a half-plane's line is walked over
/// 8 m around its point nearest the origin).
fn boundary(c: &Constraint, f: f64) -> Vec2 {
    match c {
        Constraint::Within(s) | Constraint::Outside(s) => walk(s, f),
        Constraint::Below { normal, offset } => {
            let foot = normal * (offset / normal.norm_squared());
            let dir = Vec2::new(-normal.y, normal.x) / normal.norm();
            foot + dir * ((f - 0.5) * 8.0)
        }
        Constraint::OutsidePolygon(p) => {
            let v = &p.vertices;
            let lens: Vec<f64> =
                (0..v.len()).map(|k| (v[(k + 1) % v.len()] - v[k]).norm()).collect();
            let mut rest = f.rem_euclid(1.0) * lens.iter().sum::<f64>();
            for (k, len) in lens.iter().enumerate() {
                if rest <= *len || k == v.len() - 1 {
                    return v[k] + (v[(k + 1) % v.len()] - v[k]) * (rest / len).min(1.0);
                }
                rest -= len;
            }
            unreachable!()
        }
    }
}

fn worst(cs: &[Constraint], u: Vec2) -> f64 {
    cs.iter().map(|c| c.violation(u)).fold(f64::NEG_INFINITY, f64::max)
}

/// Brute force: `p` if allowed, else every boundary sampled at `n` points (and densely around
/// each `hint`), the best allowed sample of each boundary refined by repeated zooming on its
/// parameter (which converges to the constrained optimum along that boundary: the foot of the
/// perpendicular, or the point where another constraint cuts it off).
fn brute(p: Vec2, cs: &[Constraint], n: usize, hints: &[Vec2]) -> Option<Vec2> {
    let ok = |u: Vec2| worst(cs, u) <= 1e-13;
    if ok(p) {
        return Some(p);
    }
    let mut best: Option<(f64, Vec2)> = None;
    let offer = |u: Vec2, best: &mut Option<(f64, Vec2)>| {
        let d = (u - p).norm();
        if ok(u) && best.is_none_or(|(bd, _)| d < bd) {
            *best = Some((d, u));
        }
    };
    for c in cs {
        let mut params: Vec<f64> = (0..n).map(|k| k as f64 / n as f64).collect();
        // Around a hint: the parameters of the samples nearest to it, refined.
        for h in hints {
            let (mut f0, mut d0) = (0.0, f64::INFINITY);
            for k in 0..4096 {
                let f = k as f64 / 4096.0;
                let d = (boundary(c, f) - h).norm();
                if d < d0 {
                    (f0, d0) = (f, d);
                }
            }
            params.extend((0..256).map(|k| f0 + (k as f64 - 128.0) / (4096.0 * 64.0)));
        }
        let mut local: Option<(f64, f64)> = None;
        for &f in &params {
            let u = boundary(c, f);
            let d = (u - p).norm();
            if ok(u) && local.is_none_or(|(ld, _)| d < ld) {
                local = Some((d, f));
            }
        }
        let Some((_, mut f)) = local else { continue };
        let mut w = 1.0 / n as f64;
        for _ in 0..40 {
            let mut pick = (boundary(c, f) - p).norm();
            let mut at = f;
            for k in 0..=16 {
                let g = f + w * (k as f64 / 8.0 - 1.0);
                let u = boundary(c, g);
                let d = (u - p).norm();
                if d < pick && ok(u) {
                    (pick, at) = (d, g);
                }
            }
            f = at;
            w /= 4.0;
        }
        offer(boundary(c, f), &mut best);
    }
    best.map(|(_, u)| u)
}

fn rounded(rng: &mut Lcg) -> Rounded {
    let centre = Vec2::new(2.0 * rng.next() - 1.0, 2.0 * rng.next() - 1.0) * 1.2;
    match (rng.next() * 3.0) as u32 {
        0 => Rounded::disc(centre, 0.05 + 0.9 * rng.next()),
        1 => Rounded {
            centre,
            half: Vec2::new(0.02 + 0.7 * rng.next(), 0.02 + 0.7 * rng.next()),
            radius: 0.0,
        },
        _ => Rounded {
            centre,
            half: Vec2::new(0.02 * rng.next() + 0.4 * rng.next(), 0.4 * rng.next()),
            radius: 0.02 + 0.4 * rng.next(),
        },
    }
}

/// An instance: the input disc and up to five more constraints of every kind.
fn instance(rng: &mut Lcg) -> (Vec2, Vec<Constraint>) {
    let mut cs = vec![Constraint::Within(Rounded::disc(Vec2::zeros(), 0.5 + rng.next()))];
    let more = (rng.next() * 6.0) as usize;
    for _ in 0..more {
        let c = match (rng.next() * 6.0) as u32 {
            0 | 1 => Constraint::Within(rounded(rng)),
            2 | 3 => Constraint::Outside(rounded(rng)),
            4 => {
                let r = rounded(rng);
                let shape = shield::Shape::Rounded { half: r.half, radius: r.radius.max(0.01) };
                Constraint::OutsidePolygon(Box::new(Polygon::around(&shape, r.centre, 0.0)))
            }
            _ => {
                let a = rng.next() * std::f64::consts::TAU;
                Constraint::Below { normal: Vec2::new(a.cos(), a.sin()), offset: rng.next() - 0.3 }
            }
        };
        cs.push(c);
    }
    (rng.disc(1.8), cs)
}

#[test]
fn projection_matches_brute_force_on_100k_instances() {
    const N: usize = 100_000;
    let results: Vec<(usize, usize, usize, usize)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..2u64)
            .map(|w| {
                scope.spawn(move || {
                    let mut rng = Lcg(0x5EED_0000 + w);
                    let (mut empty, mut moved, mut corners, mut hinted) = (0, 0, 0, 0);
                    for i in 0..N / 2 {
                        let (p, cs) = instance(&mut rng);
                        let ours = project(p, &cs);
                        let mut theirs = brute(p, &cs, 256, &[]);
                        if let Some(u) = ours {
                            let v = worst(&cs, u);
                            assert!(v <= 1e-12 * 4.0, "instance {w}/{i}: {u:?} outside by {v}\n{cs:?}");
                            // A sliver of the set narrower than the sampling: look again, densely
                            // around the enumerated answer.
                            if theirs.is_none_or(|b| (b - p).norm() > (u - p).norm() + 1e-9) {
                                hinted += 1;
                                theirs = brute(p, &cs, 256, &[u]);
                            }
                        }
                        match (ours, theirs) {
                            (Some(u), Some(b)) => {
                                let (du, db) = ((u - p).norm(), (b - p).norm());
                                assert!(
                                    (du - db).abs() <= 1e-9,
                                    "instance {w}/{i}: enumerated {u:?} at {du}, brute force {b:?} \
                                     at {db}\np = {p:?}\n{cs:?}"
                                );
                                if du > 0.0 {
                                    moved += 1;
                                }
                                if cs.iter().filter(|c| c.violation(u).abs() <= 1e-9).count() >= 2 {
                                    corners += 1;
                                }
                            }
                            (None, None) => empty += 1,
                            (o, b) => panic!(
                                "instance {w}/{i}: enumerated {o:?}, brute force {b:?}\np = {p:?}\n{cs:?}"
                            ),
                        }
                    }
                    (empty, moved, corners, hinted)
                })
            })
            .collect();
        workers.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let total =
        results.iter().fold((0, 0, 0, 0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2, a.3 + b.3));
    let (empty, moved, corners, hinted) = total;
    eprintln!("empty {empty}, projected {moved}, at a crossing {corners}, looked again {hinted}");
    // Every kind of answer is exercised: empty sets, projections, crossings of two boundaries.
    assert!(empty > 1_000 && moved > 30_000 && corners > 5_000, "{total:?}");
    // The second, hinted look is the exception.
    assert!(hinted < N / 100, "{total:?}");
}

/// The two-disc fast path of the common step gives the general projection's answer.
#[test]
fn two_disc_fast_path_equals_the_general_projection() {
    let mut rng = Lcg(7);
    let mut corners = 0;
    for i in 0..50_000 {
        let p = rng.disc(0.6);
        let a = Disc { centre: Vec2::zeros(), radius: 0.2 };
        let b = Disc { centre: rng.disc(0.5), radius: 0.05 + 0.4 * rng.next() - 0.02 };
        let fast = project_two(p, &a, &b);
        let cs = [a, b].map(|d| Constraint::Within(Rounded::disc(d.centre, d.radius.max(0.0))));
        let general = if b.radius < 0.0 { None } else { project(p, &cs) };
        match (fast, general) {
            (Some(u), Some(v)) => {
                assert!((u - v).norm() <= 1e-12, "instance {i}: {u:?} vs {v:?}");
                if cs.iter().all(|c| c.violation(u).abs() <= 1e-12) {
                    corners += 1;
                }
            }
            (None, None) => {}
            (f, g) => panic!("instance {i}: fast {f:?}, general {g:?}"),
        }
    }
    assert!(corners > 1_000, "the crossing case was hit only {corners} times");
}
