//! `Shield::filter_into` reuses the caller's report: it must give exactly what `filter` gives,
//! whatever the report held before.

mod common;

use shield::{Hit, Mode, Report, TargetState, Vec2};

#[test]
fn filter_into_a_used_report_equals_filter() {
    for mode in [Mode::Exact, Mode::CbfQp, Mode::None] {
        let case = common::case1();
        let mut fresh = common::shield(&case, mode);
        let mut reused = fresh.clone();
        let mut x = Vec2::new(2.0, 2.5);
        let centres = case.starts.clone();
        fresh.reset(x, &centres, 0).unwrap();
        reused.reset(x, &centres, 0).unwrap();
        let targets: Vec<TargetState> =
            centres.iter().map(|&c| TargetState { position: c, velocity: Vec2::zeros() }).collect();
        // Stale contents, hits included, that a correct reuse overwrites.
        let stale = Hit { task: 9, region: 9, t: -1, lateness: 5, completed: true };
        let mut report = Report { hits: vec![stale], barrier: -7.0, ..Report::default() };
        let mut steps_with_hits = 0;
        for t in 0..case.horizon {
            // Straight at charger1 at full speed, then a tight circle inside it.
            let to = centres[0] - x;
            let u = if to.norm() > 0.1 { to * (0.2 / to.norm()) } else { Vec2::new(0.0, 0.05) };
            let a = fresh.filter(x, u, &targets, t).unwrap();
            reused.filter_into(x, u, &targets, t, &mut report).unwrap();
            assert_eq!(a, report, "{mode:?}, t = {t}");
            steps_with_hits += usize::from(!a.hits.is_empty());
            x += a.action;
        }
        // The reused report went through steps with and without hits.
        assert!(steps_with_hits > 0 && steps_with_hits < case.horizon as usize, "{mode:?}");
    }
}

/// A region's own defects are named before anything that depends on its size.
#[test]
fn region_errors_name_the_region_and_what_is_wrong() {
    let spec = stl::parse("F[0,50] charger1").unwrap();
    let with = |shape, v_max| {
        let regions =
            vec![shield::Region { name: "charger1".into(), shape, v_max, envelope: None }];
        let mut config = shield::Config::new(0.2, 0.04);
        config.qp_margin = 0.05;
        shield::Shield::new(&spec, regions, config).unwrap_err().to_string()
    };
    let e = with(shield::Shape::Disc { radius: -0.5 }, 0.03);
    assert!(e.contains("region 'charger1'") && e.contains("shape sizes must be positive"), "{e}");
    let e = with(shield::Shape::Disc { radius: 0.5 }, -1.0);
    assert!(e.contains("v_max = -1 must be a non-negative speed"), "{e}");
    let e = with(shield::Shape::Disc { radius: 0.5 }, 0.5);
    assert!(e.contains("could never be caught or held"), "{e}");
    let e = with(shield::Shape::Disc { radius: 0.04 }, 0.03);
    assert!(e.contains("qp_margin") && e.contains("leaves nothing of region 'charger1'"), "{e}");
}

/// An action too large to square is corrected as the action of length `1e6 u_max` in its
/// direction (the shield's `TAME`): to the boundary, not to zero.
#[test]
fn a_huge_action_is_corrected_along_its_direction() {
    let c = common::case1();
    for mode in [Mode::Exact, Mode::CbfQp] {
        let mut s = common::shield(&c, mode);
        let x = Vec2::new(1.2, 1.5);
        s.reset(x, &c.starts, 0).unwrap();
        let targets: Vec<TargetState> = c
            .starts
            .iter()
            .map(|&p| TargetState { position: p, velocity: Vec2::zeros() })
            .collect();
        let mut twin = s.clone();
        let limit = Vec2::new(1.0, 1.0).normalize() * (1e6 * 0.2);
        let far = s.filter(x, limit, &targets, 0).unwrap().action;
        let huge = twin.filter(x, Vec2::new(1e154, 1e154), &targets, 0).unwrap().action;
        assert!((far - huge).norm() < 1e-5, "{mode:?}: {far} vs {huge}");
        assert!(huge.norm() > 0.1, "{mode:?}: {huge}");
    }
}

/// The shield's plan is of the future: a step at an earlier time than the last is refused.
#[test]
fn a_step_back_in_time_is_refused() {
    let c = common::case1();
    let mut s = common::shield(&c, Mode::Exact);
    let x = Vec2::new(1.2, 1.5);
    s.reset(x, &c.starts, 0).unwrap();
    let targets: Vec<TargetState> =
        c.starts.iter().map(|&p| TargetState { position: p, velocity: Vec2::zeros() }).collect();
    s.filter(x, Vec2::zeros(), &targets, 3).unwrap();
    s.filter(x, Vec2::zeros(), &targets, 3).unwrap();
    let err = s.filter(x, Vec2::zeros(), &targets, 2).unwrap_err();
    assert_eq!(err, shield::Error::TimeWentBack { t: 2, last: 3 });
    assert!(err.to_string().contains("t = 2 is before the last step's t = 3"), "{err}");
    s.reset(x, &c.starts, 0).unwrap();
    assert!(s.filter(x, Vec2::zeros(), &targets, 0).is_ok());
}
