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
