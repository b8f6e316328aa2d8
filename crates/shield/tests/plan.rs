//! Sequence search on the two case studies, feasible starts, and input errors.

mod common;

use common::{Lcg, case1, case2, shield};
use shield::{Config, Error, Mode, Region, Shape, Shield, TargetState, Vec2};

/// `docs/DESIGN.md` §5.2: a feasible sequence exists from at least 95 % of the starts drawn
/// uniformly within 3 m of the first target.
#[test]
fn search_finds_a_feasible_plan_from_most_starts_near_the_first_target() {
    for (name, case) in [("case1", case1()), ("case2", case2())] {
        let mut sh = shield(&case, Mode::Exact);
        let mut rng = Lcg(99);
        let draws = 2000;
        let mut feasible = 0;
        for _ in 0..draws {
            let x = case.starts[0] + rng.disc(3.0);
            if sh.reset(x, &case.starts, 0).unwrap() >= 0.0 {
                feasible += 1;
            }
        }
        let rate = feasible as f64 / draws as f64;
        println!("{name}: feasible from {feasible} of {draws} starts ({:.1} %)", 100.0 * rate);
        assert!(rate >= 0.95, "{name}: feasible from only {:.1} % of starts", 100.0 * rate);
    }
}

#[test]
fn plans_follow_each_task_order_and_plan_periodic_visits_late() {
    let case = case2();
    let mut sh = shield(&case, Mode::Exact);
    sh.reset(Vec2::new(3.5, 6.0), &case.starts, 0).unwrap();
    let plan: Vec<(usize, i64, i64)> =
        sh.plan().iter().map(|e| (e.task, e.release, e.deadline)).collect();
    // target1 by 60, the charger by 110 (left at its deadline), target2 in [150,180], the charger
    // again between 190 and 220: the visit at or after b = 190 ends the periodic task.
    assert_eq!(plan, vec![(0, 0, 60), (2, 0, 110), (1, 150, 180), (2, 190, 220)]);
    assert!(sh.plan()[1].depart_at_deadline && !sh.plan()[3].depart_at_deadline);
    let case = case1();
    let mut sh = shield(&case, Mode::Exact);
    sh.reset(Vec2::new(2.0, 2.0), &case.starts, 0).unwrap();
    let deadlines: Vec<i64> = sh.plan().iter().map(|e| e.deadline).collect();
    assert_eq!(deadlines, vec![90, 180, 270]);
    // Alternatives: near charger1, the first visit uses it.
    assert_eq!(sh.plan()[0].region(), 0);
}

/// A start is feasible (paper Def. 2) where its barrier is non-negative: at the first target,
/// but not far outside the world, from where no plan meets the deadlines. (The simulator draws
/// starts until one is feasible: `sim::Env::reset`.)
#[test]
fn feasible_and_infeasible_starts() {
    let case = case2();
    let mut sh = shield(&case, Mode::Exact);
    assert!(sh.reset(case.starts[0], &case.starts, 0).unwrap() >= 0.0);
    assert!(sh.reset(Vec2::new(550.0, 550.0), &case.starts, 0).unwrap() < 0.0);
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let case = case1();
    let mut sh = shield(&case, Mode::CbfQp);
    let targets: Vec<TargetState> = case
        .starts
        .iter()
        .map(|&position| TargetState { position, velocity: Vec2::zeros() })
        .collect();
    assert!(matches!(sh.filter(Vec2::zeros(), Vec2::zeros(), &targets, 0), Err(Error::NotReset)));
    sh.reset(Vec2::new(2.0, 2.0), &case.starts, 0).unwrap();
    let nan = Vec2::new(f64::NAN, 0.0);
    let err = sh.filter(Vec2::new(2.0, 2.0), nan, &targets, 0).unwrap_err();
    assert_eq!(err.to_string(), "non-finite action: NaN");
    assert!(matches!(
        sh.filter(nan, Vec2::zeros(), &targets, 0),
        Err(Error::NonFinite { what: "agent position", .. })
    ));
    let mut bad = targets.clone();
    bad[1].velocity = Vec2::new(0.0, f64::INFINITY);
    assert!(matches!(
        sh.filter(Vec2::new(2.0, 2.0), Vec2::zeros(), &bad, 0),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        sh.filter(Vec2::new(2.0, 2.0), Vec2::zeros(), &targets[..1], 0),
        Err(Error::TargetCount { expected: 2, got: 1 })
    ));
    assert!(matches!(
        sh.reset(Vec2::new(2.0, 2.0), &case.starts[..1], 0),
        Err(Error::TargetCount { .. })
    ));
    // Infinities of both signs, which cancel in no sum.
    bad[1].velocity = Vec2::new(f64::INFINITY, f64::NEG_INFINITY);
    assert!(matches!(
        sh.filter(Vec2::new(2.0, 2.0), Vec2::zeros(), &bad, 0),
        Err(Error::NonFinite { what: "target velocity", .. })
    ));
    // Finite inputs whose sum overflows are still finite inputs: the action is bounded.
    let huge = Vec2::new(f64::MAX, f64::MAX);
    let report = sh.filter(Vec2::new(2.0, 2.0), huge, &targets, 0).unwrap();
    assert!(report.action.norm() <= 0.2 * (1.0 + 1e-9), "{:?}", report.action);
    // The shield still works after refusing bad input.
    assert!(sh.filter(Vec2::new(2.0, 2.0), Vec2::new(0.1, 0.0), &targets, 0).is_ok());

    let spec = stl::parse(case.spec).unwrap();
    let fast = vec![
        Region {
            name: "charger1".into(),
            shape: Shape::Disc { radius: 0.5 },
            v_max: 0.5,
            envelope: None,
        },
        case.regions[1].clone(),
    ];
    let err = Shield::new(&spec, fast, Config::new(0.2, 0.04)).unwrap_err();
    assert!(err.to_string().contains("could never be caught"), "{err}");
    let err = Shield::new(&spec, case.regions.clone(), Config::new(0.2, 0.3)).unwrap_err();
    assert!(err.to_string().starts_with("invalid d_max"), "{err}");
    let err = Shield::new(
        &stl::parse("F[0,9] chargr1").unwrap(),
        case.regions.clone(),
        Config::new(0.2, 0.04),
    )
    .unwrap_err();
    assert_eq!(err.to_string(), "unknown region 'chargr1' (did you mean 'charger1'?)");
}

/// A periodic task over 700,000 steps plans 7,000 visits: the search keeps its own stack, so
/// planning them needs no call stack deeper than a short plan's (a recursion one level per
/// event overflowed here).
#[test]
fn a_plan_of_thousands_of_visits_needs_no_deep_call_stack() {
    let run = || {
        let spec = stl::parse("G[0,699000] F[0,100] dock").unwrap();
        let regions = vec![Region {
            name: "dock".into(),
            shape: Shape::Disc { radius: 0.5 },
            v_max: 0.0,
            envelope: None,
        }];
        let mut sh = Shield::new(&spec, regions, Config::new(0.2, 0.04)).unwrap();
        let centre = [Vec2::new(5.0, 5.0)];
        let b = sh.reset(Vec2::new(5.0, 6.0), &centre, 0).unwrap();
        assert!(b >= 0.0, "barrier {b}");
        assert_eq!(sh.plan().len(), 6990);
        let targets = [TargetState { position: centre[0], velocity: Vec2::zeros() }];
        for t in 0..3 {
            let r = sh.filter(Vec2::new(5.0, 6.0), Vec2::new(0.2, 0.0), &targets, t).unwrap();
            assert!(r.feasible);
        }
    };
    // 256 KiB of stack: a frame per event of the plan would need several times that.
    std::thread::Builder::new().stack_size(256 << 10).spawn(run).unwrap().join().unwrap();
}
