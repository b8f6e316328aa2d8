//! A world that fights back, for testing the exact shield's claim (`docs/exact-shield.md`,
//! "The claim"): the disturbance and the moves of the regions are chosen after the shield
//! has acted, each the worst of a set of candidates for the state it leads to.
//!
//! A state is scored by the least of the shield's own barrier there (in steps) and the
//! clearance, in steps of `u_max`, to every region the task keeps the agent out of or inside
//! (a region to avoid, the region an until keeps, the region of a visit being held or waited
//! in). The disturbance, exactly `d_max` long, is the worst of sixteen directions, against
//! the action, and toward or away from the first event's region and the nearest region to
//! avoid. Each region, in table order, then makes the worst of nine moves at full speed,
//! straight at the agent or away from it, around it either way, along an axis, or staying
//! put, within the world's bounds. Greedy, step by step, except for feints: in three of four
//! episodes the regions alternate phases of [`FEINTS`] steps (by episode) in which each makes
//! the *best* of its moves for the shield (a target comes to meet the agent, a region to
//! avoid backs off, baiting the shield's choice among alternatives and its route) with phases
//! of the worst. No claim to the worst case over a whole episode, only a strong adversary
//! that needs no knowledge of the shield's internals.

use shield::{Engagement, Shield, TaskKind, Vec2};

/// The score of the agent at `x` with the regions at `centres`, at time `t` (lower is worse
/// for the shield).
fn score(shield: &Shield, x: Vec2, centres: &[Vec2], t: i64) -> f64 {
    let b = shield.barrier_at(x, t, centres).unwrap_or(f64::INFINITY);
    let regions = shield.regions();
    let sd = |r: usize| regions[r].shape.signed_distance(centres[r], x);
    let mut clear = f64::INFINITY;
    for task in shield.tasks() {
        match task.kind {
            TaskKind::Invariant { region, inside: false, .. } => clear = clear.min(sd(region)),
            TaskKind::Until { keep, .. } => clear = clear.min(-sd(keep)),
            _ => {}
        }
    }
    if let Some(e) = shield.plan().first()
        && shield.engagement() != Engagement::Approach
    {
        clear = clear.min(-sd(e.region()));
    }
    b.min(clear / shield.config().u_max)
}

/// A unit vector along `v`, or `None` for a zero one.
fn unit(v: Vec2) -> Option<Vec2> {
    let n = v.norm();
    (n > 0.0 && n.is_finite()).then(|| v / n)
}

/// The disturbance after the shield's action `u` at `x` (time `t`), with the regions still
/// at `centres`: the worst candidate of length `d_max` for the state at `t + 1`.
pub(crate) fn disturbance(
    shield: &Shield,
    x: Vec2,
    u: Vec2,
    centres: &[Vec2],
    t: i64,
    d_max: f64,
) -> Vec2 {
    if d_max == 0.0 {
        return Vec2::zeros();
    }
    let mut dirs: Vec<Vec2> = (0..16)
        .map(|k| {
            let a = f64::from(k) * std::f64::consts::TAU / 16.0;
            Vec2::new(a.cos(), a.sin())
        })
        .collect();
    dirs.extend(unit(-u));
    let z = x + u;
    if let Some(e) = shield.plan().first() {
        let c = centres[e.region()];
        dirs.extend(unit(z - c));
        dirs.extend(unit(c - z));
    }
    let nearest_avoid = shield
        .tasks()
        .iter()
        .filter_map(|task| match task.kind {
            TaskKind::Invariant { region, inside: false, .. } => Some(region),
            _ => None,
        })
        .min_by(|&a, &b| (centres[a] - z).norm().total_cmp(&(centres[b] - z).norm()));
    if let Some(r) = nearest_avoid {
        dirs.extend(unit(centres[r] - z));
    }
    // The first of the worst candidates.
    let mut worst: Option<(f64, Vec2)> = None;
    for dir in dirs {
        let d = dir * d_max;
        let s = score(shield, z + d, centres, t + 1);
        if worst.is_none_or(|(w, _)| s < w) {
            worst = Some((s, d));
        }
    }
    worst.map_or(Vec2::zeros(), |(_, d)| d)
}

/// The half-periods of the regions' feints, by episode: `FEINTS[(seed + index + episode) % 4]`
/// for the episode's RNG stream `(seed, index, episode)`; 0 is greedy throughout.
pub(crate) const FEINTS: [u32; 4] = [0, 3, 10, 40];

/// Whether, under a feint of half-period `feint`, the regions bait the shield at time `t`
/// (the first half of every period) rather than fight it.
pub(crate) fn baiting(feint: u32, t: u32) -> bool {
    feint > 0 && (t / feint) % 2 == 0
}

/// Region `k`'s move after the agent reached `x` (time `t + 1`), with the regions before it
/// in the table already moved in `centres`: the worst of its candidate moves of length
/// `v_max` (the best one if `bait`), held inside `[min, max]` and its envelope. Writes the new centre into
/// `centres[k]`.
pub(crate) fn region_move(
    shield: &Shield,
    k: usize,
    x: Vec2,
    centres: &mut [Vec2],
    t: i64,
    (min, max): (Vec2, Vec2),
    bait: bool,
) {
    let region = &shield.regions()[k];
    let v = region.v_max;
    let from = centres[k];
    if v == 0.0 {
        return;
    }
    let mut moves = vec![Vec2::zeros()];
    for k in 0..4 {
        let a = f64::from(k) * std::f64::consts::FRAC_PI_2;
        moves.push(Vec2::new(a.cos(), a.sin()) * v);
    }
    if let Some(away) = unit(from - x) {
        moves.push(away * v);
        moves.push(-away * v);
        moves.push(Vec2::new(-away.y, away.x) * v);
        moves.push(Vec2::new(away.y, -away.x) * v);
    }
    // The worst candidate (the best one when baiting), the first of equals.
    let sign = if bait { -1.0 } else { 1.0 };
    let mut chosen: Option<(f64, Vec2)> = None;
    for m in moves {
        let p = from + m;
        let p = Vec2::new(p.x.clamp(min.x, max.x), p.y.clamp(min.y, max.y));
        // Inside its envelope too: the nearest point of it is no farther than `p`.
        centres[k] = region.envelope.as_ref().map_or(p, |e| e.nearest(p));
        let s = sign * score(shield, x, centres, t + 1);
        if chosen.is_none_or(|(w, _)| s < w) {
            chosen = Some((s, centres[k]));
        }
    }
    centres[k] = chosen.map_or(from, |(_, c)| c);
}

#[cfg(test)]
mod tests {
    use super::*;
    use shield::{Config, Region, Shape};

    /// A target to visit flees the agent when it fights and comes to meet it when it baits,
    /// and a feint alternates the two in phases of its half-period.
    #[test]
    fn a_target_flees_when_fighting_and_comes_when_baiting() {
        let spec = stl::parse("F[0,60] goal").unwrap();
        let region = Region {
            name: "goal".into(),
            shape: Shape::Disc { radius: 0.5 },
            v_max: 0.05,
            envelope: None,
        };
        let mut shield = Shield::new(&spec, vec![region], Config::new(0.2, 0.0)).unwrap();
        let (x, c) = (Vec2::new(0.0, 0.0), Vec2::new(5.0, 0.0));
        assert!(shield.reset(x, &[c], 0).unwrap() >= 0.0);
        let bounds = (Vec2::new(-10.0, -10.0), Vec2::new(10.0, 10.0));
        for (bait, expected) in [(false, 5.05), (true, 4.95)] {
            let mut centres = [c];
            region_move(&shield, 0, x, &mut centres, 0, bounds, bait);
            assert!((centres[0] - Vec2::new(expected, 0.0)).norm() < 1e-12, "{bait}: {centres:?}");
        }
        let phases: Vec<bool> = (0..8).map(|t| baiting(2, t)).collect();
        assert_eq!(phases, [true, true, false, false, true, true, false, false]);
        assert!((0..100).all(|t| !baiting(0, t)));
    }
}
