//! The closed-form CBF-QP against its KKT conditions and against Clarabel, on random instances
//! covering every active set.

mod common;

use common::Lcg;
use shield::Vec2;
use shield::qp::{Constraint, Solution, clarabel, closed_form};

const K: f64 = 1e4;
const U_MAX: f64 = 0.2;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum Case {
    NoCorrection,
    Disc,
    Constraint,
    Both,
    Slack,
    DiscAndSlack,
}

/// Checks the KKT conditions of `min |u|^2 + K eps` s.t. `a.u + eps >= beta`, `eps >= 0`,
/// `|u + u_rl|^2 <= u_max^2`, and returns the active set.
fn kkt(u_rl: Vec2, c: &Constraint, s: &Solution) -> Case {
    let tol = 1e-9;
    let (u, eps) = (s.u, s.eps);
    let w = u + u_rl;
    let g = w.norm() - U_MAX;
    let slack_row = c.a.dot(&u) + eps - c.beta;
    assert!(g <= tol * U_MAX, "input bound violated by {g}");
    assert!(eps >= 0.0);
    assert!(slack_row >= -tol * (1.0 + c.beta.abs()), "constraint violated by {slack_row}");
    let disc = g.abs() <= 1e-9 * U_MAX;
    let hp = slack_row.abs() <= 1e-9 * (1.0 + c.beta.abs());
    let slack = eps > 1e-12 * (1.0 + c.beta.abs());
    // Stationarity: 2u - lambda a + 2 mu w = 0 and K - lambda - nu = 0, with the multipliers
    // of inactive constraints zero.
    let (lambda, mu) = match (hp || slack, disc) {
        (false, false) => (0.0, 0.0),
        (true, false) => (if slack { K } else { 2.0 * u.dot(&c.a) / c.a.norm_squared() }, 0.0),
        (false, true) => (0.0, -u.dot(&w) / w.norm_squared()),
        (true, true) if slack => (K, (K * c.a - 2.0 * u).dot(&w) / (2.0 * w.norm_squared())),
        (true, true) => {
            // Solve [-a, 2w] (lambda, mu) = -2u.
            let (m11, m12, m21, m22) = (-c.a.x, 2.0 * w.x, -c.a.y, 2.0 * w.y);
            let det = m11 * m22 - m12 * m21;
            let (r1, r2) = (-2.0 * u.x, -2.0 * u.y);
            ((r1 * m22 - m12 * r2) / det, (m11 * r2 - m21 * r1) / det)
        }
    };
    let residual = 2.0 * u - lambda * c.a + 2.0 * mu * w;
    let scale = 1.0 + 2.0 * u.norm() + lambda.abs() * c.a.norm() + 2.0 * mu.abs() * w.norm();
    assert!(
        residual.norm() <= 1e-9 * scale,
        "stationarity residual {} (scale {scale})",
        residual.norm()
    );
    assert!((-1e-9 * (1.0 + K)..=K * (1.0 + 1e-9)).contains(&lambda), "lambda {lambda}");
    assert!(mu >= -1e-9 * (1.0 + mu.abs()), "mu {mu}");
    match (disc, hp && !slack, slack) {
        (false, false, false) => Case::NoCorrection,
        (true, false, false) => Case::Disc,
        (false, true, false) => Case::Constraint,
        (true, true, false) => Case::Both,
        (false, _, true) => Case::Slack,
        (true, _, true) => Case::DiscAndSlack,
    }
}

fn instance(rng: &mut Lcg) -> (Vec2, Constraint) {
    // The learner's action: inside or outside the input disc; the gradient: the barrier's scale
    // (|db/dx| = 1/(u_max - d_max) ~ 6) or much smaller (where the slack wins).
    let u_rl = rng.disc(2.0 * U_MAX);
    let dir = rng.disc(1.0);
    let dir = if dir.norm() > 1e-3 { dir / dir.norm() } else { Vec2::new(1.0, 0.0) };
    let scale = match (rng.next() * 4.0) as u32 {
        0 => 6.25,
        1 => 0.01 + rng.next(),
        2 => 10f64.powf(-3.0 + 4.0 * rng.next()),
        // Tiny gradients, where paying the slack beats any correction (K a / 2 inside the disc).
        _ => 10f64.powf(-6.0 + 2.0 * rng.next()),
    };
    let a = dir * scale;
    let beta = (rng.next() - 0.4) * 3.0 * scale * U_MAX;
    (u_rl, Constraint { a, beta })
}

#[test]
fn closed_form_satisfies_kkt_and_matches_clarabel_on_100k_instances() {
    let mut rng = Lcg(20241214);
    let mut counts = std::collections::BTreeMap::new();
    for i in 0..100_000 {
        let (u_rl, c) = instance(&mut rng);
        let s = closed_form(u_rl, U_MAX, K, &c);
        *counts.entry(kkt(u_rl, &c, &s)).or_insert(0u32) += 1;
        let reference =
            clarabel(u_rl, U_MAX, K, &[c]).unwrap_or_else(|e| panic!("instance {i}: {e}"));
        let tol = 1e-7 * (1.0 + s.objective.abs());
        assert!(
            (s.objective - reference.objective).abs() <= tol,
            "instance {i}: closed form {} vs Clarabel {}",
            s.objective,
            reference.objective
        );
    }
    for case in [
        Case::NoCorrection,
        Case::Disc,
        Case::Constraint,
        Case::Both,
        Case::Slack,
        Case::DiscAndSlack,
    ] {
        let n = counts.get(&case).copied().unwrap_or(0);
        assert!(n >= 500, "case {case:?} seen only {n} times: {counts:?}");
    }
}
