//! The CBF-QP in closed loop against a learner that rides the barrier's edge.

mod common;

use common::{Case, Lcg, case1, case2, run, satisfied};
use shield::{Config, Mode, Shield, Vec2};

/// Sideways to the first target and a little away from it, at full speed: the learner that
/// keeps the barrier at zero and leaves the approach to the last moment.
fn edge_rider(sh: &Shield, x: Vec2, centres: &[Vec2]) -> Vec2 {
    let Some(first) = sh.plan().first() else { return Vec2::zeros() };
    let away = x - centres[first.region()];
    let away = if away.norm() > 0.0 { away / away.norm() } else { Vec2::new(1.0, 0.0) };
    let side = Vec2::new(-away.y, away.x);
    (side + 0.5 * away).normalize() * 0.2
}

/// Violated episodes out of `episodes`, from starts uniform within 3 m of the first target,
/// uniform disturbances and targets drifting at their speed bound.
fn violations(case: &Case, qp_margin: f64, episodes: usize, seed: u64) -> usize {
    let spec = stl::parse(case.spec).unwrap();
    let config = Config { qp_margin, ..Config::new(0.2, 0.04).with_mode(Mode::CbfQp) };
    let mut sh = Shield::new(&spec, case.regions.clone(), config).unwrap();
    let mut rng = Lcg(seed);
    let mut violated = 0;
    let mut checked = 0;
    while checked < episodes {
        let x0 = case.starts[0] + rng.disc(3.0);
        if sh.reset(x0, &case.starts, 0).unwrap() < 0.0 {
            continue;
        }
        checked += 1;
        let headings: Vec<Vec2> = case.regions.iter().map(|_| rng.disc(1.0)).collect();
        let mut noise = Lcg(seed ^ checked as u64);
        let mut policy =
            |sh: &Shield, x: Vec2, centres: &[Vec2], _t: i64| edge_rider(sh, x, centres);
        let mut nature = |_: &Shield, _x: Vec2, _u: Vec2, _c: &[Vec2], _t: i64| {
            let moves: Vec<Vec2> = headings
                .iter()
                .zip(&case.regions)
                .map(|(h, r)| if h.norm() > 0.0 { h / h.norm() * r.v_max } else { *h })
                .collect();
            (noise.disc(0.04), moves)
        };
        let ep = run(case, &mut sh, x0, &mut policy, &mut nature);
        if !satisfied(case, &ep).0 {
            violated += 1;
        }
    }
    violated
}

#[test]
fn a_five_centimetre_margin_keeps_an_edge_riding_learner_in_time() {
    for (name, case) in [("case1", case1()), ("case2", case2())] {
        let bare = violations(&case, 0.0, 200, 5);
        let kept = violations(&case, 0.05, 200, 5);
        println!("{name}: violated {bare} of 200 without the margin, {kept} with 5 cm");
        // The paper's condition, applied once per step, lets this learner slip out: the gap
        // the margin exists for. With it, no episode is lost.
        assert!(
            bare > 0,
            "{name}: the unmargined QP no longer loses any episode; revisit the margin"
        );
        assert_eq!(kept, 0, "{name}: {kept} of 200 episodes violated with a 5 cm margin");
    }
}
