//! A world that fights back, for testing the exact shield's claim (`docs/exact-shield.md`,
//! "The claim"): the disturbance and the moves of the regions are chosen after the shield
//! has acted, each the worst of a set of candidates for the state it leads to.
//!
//! A state is scored by the least of the shield's own barrier there (in steps) and the
//! clearance, in steps of `u_max`, to every region the task keeps the agent out of or inside
//! (a region to avoid, the region an until keeps, the region of a visit being held or waited
//! in). The disturbance, exactly `d_max` long, is the worst of sixteen directions, against
//! the action, and toward or away from the first event's region and the nearest region to
//! avoid. Each region, in table order, then makes the worst of eight moves at full speed,
//! straight at the agent or away from it, around it either way, or staying put, within the
//! world's bounds. Greedy, step by step: no claim to the worst case over a whole episode,
//! only a strong adversary that needs no knowledge of the shield's internals.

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

/// Region `k`'s move after the agent reached `x` (time `t + 1`), with the regions before it
/// in the table already moved in `centres`: the worst of its candidate moves of length
/// `v_max`, held inside `[min, max]`. Writes the new centre into `centres[k]`.
pub(crate) fn region_move(
    shield: &Shield,
    k: usize,
    x: Vec2,
    centres: &mut [Vec2],
    t: i64,
    (min, max): (Vec2, Vec2),
) {
    let v = shield.regions()[k].v_max;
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
    let mut worst = (f64::INFINITY, from);
    for m in moves {
        let p = from + m;
        centres[k] = Vec2::new(p.x.clamp(min.x, max.x), p.y.clamp(min.y, max.y));
        let s = score(shield, x, centres, t + 1);
        if s < worst.0 {
            worst = (s, centres[k]);
        }
    }
    centres[k] = worst.1;
}
