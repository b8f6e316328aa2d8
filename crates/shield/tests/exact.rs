//! The exact shield against an adversary: from a feasible start, no disturbance and no target
//! motion within the bounds may ever push the barrier below 0, and the STL monitor must judge
//! every episode satisfied.

mod common;

use common::{Case, Lcg, case1, case2, run, satisfied, shield};
use shield::{Mode, Shield, Vec2};

/// Candidate directions for the adversary.
fn directions(n: usize) -> Vec<Vec2> {
    (0..n)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / n as f64;
            Vec2::new(a.cos(), a.sin())
        })
        .collect()
}

/// The adversary: every step, each target in turn, then the disturbance, picks the move within
/// its bound that lowers the current plan's barrier at the next state most.
fn adversary(case: &Case) -> impl FnMut(&Shield, Vec2, Vec2, &[Vec2], i64) -> (Vec2, Vec<Vec2>) {
    let dirs = directions(16);
    let speeds: Vec<f64> = case.regions.iter().map(|r| r.v_max).collect();
    move |sh: &Shield, x, u, centres, t| {
        // Barrier of the current plan at the next step, before any hit is registered.
        let probe = |cs: &[Vec2], xn: Vec2| sh.barrier_at(xn, t + 1, cs).unwrap();
        let mut moved: Vec<Vec2> = centres.to_vec();
        let mut moves = vec![Vec2::zeros(); centres.len()];
        let mut xn = x + u;
        for k in 0..centres.len() {
            let mut best = (f64::INFINITY, Vec2::zeros());
            for &d in dirs.iter().chain(std::iter::once(&Vec2::zeros())) {
                let m = d * speeds[k];
                moved[k] = centres[k] + m;
                let b = probe(&moved, xn);
                if b < best.0 {
                    best = (b, m);
                }
            }
            moves[k] = best.1;
            moved[k] = centres[k] + best.1;
        }
        let mut best = (f64::INFINITY, Vec2::zeros());
        for &d in &dirs {
            let b = probe(&moved, x + u + d * 0.04);
            if b < best.0 {
                best = (b, d * 0.04);
            }
        }
        xn += best.1;
        let _ = xn;
        (best.1, moves)
    }
}

fn check(case: Case, episodes: usize, seed: u64) {
    let mut rng = Lcg(seed);
    let mut sh = shield(&case, Mode::Exact);
    let mut checked = 0;
    for e in 0..episodes {
        // A feasible start within 3 m of the first target's start.
        let mut x0 = None;
        for _ in 0..100 {
            let x = case.starts[0] + rng.disc(3.0);
            if sh.reset(x, &case.starts, 0).unwrap() >= 0.0 {
                x0 = Some(x);
                break;
            }
        }
        let Some(x0) = x0 else { continue };
        // Alternate a random learner and a greedy one that heads for a far goal and ignores the
        // task (the one that violates it when unshielded).
        let mut policy_rng = Lcg(seed ^ ((e as u64 + 1) * 0x9E37));
        let goal = Vec2::new(2.0, 8.0);
        let greedy = e % 2 == 1;
        let mut policy = |_: &Shield, x: Vec2, _: &[Vec2], _: i64| {
            if greedy {
                let d = goal - x;
                if d.norm() > 1e-9 { d * (0.2f64.min(d.norm()) / d.norm()) } else { Vec2::zeros() }
            } else {
                policy_rng.disc(0.2)
            }
        };
        let mut nature = adversary(&case);
        let ep = run(&case, &mut sh, x0, &mut policy, &mut nature);
        let (at, worst) = ep
            .barrier
            .iter()
            .cloned()
            .enumerate()
            .fold((0, f64::INFINITY), |a, (i, b)| if b < a.1 { (i, b) } else { a });
        assert!(
            worst >= 0.0,
            "episode {e}: barrier fell to {worst} (start {x0:?}):\n{}",
            ep.log[at.saturating_sub(30)..=at].join("\n")
        );
        assert!(ep.feasible.iter().all(|&f| f), "episode {e}: an infeasible step");
        let (sat, rho) = satisfied(&case, &ep);
        assert!(sat, "episode {e}: the monitor judges the task violated (robustness {rho})");
        checked += 1;
    }
    assert!(checked >= episodes * 9 / 10, "only {checked} of {episodes} starts were feasible");
}

/// Episodes per case: 40 in the test suite; `SHIELD_ADVERSARY_EPISODES` runs more.
fn episodes() -> usize {
    std::env::var("SHIELD_ADVERSARY_EPISODES").ok().and_then(|v| v.parse().ok()).unwrap_or(40)
}

#[test]
fn case1_exact_never_violates_under_an_adversary() {
    check(case1(), episodes(), 1);
}

#[test]
fn case2_exact_never_violates_under_an_adversary() {
    check(case2(), episodes(), 2);
}
