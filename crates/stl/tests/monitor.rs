//! The monitors against the reference semantics, and against each other.

mod common;

use common::{SIGNALS, columns, formula, rho, sat, trace};
use proptest::prelude::*;
use stl::{Error, Mode, Monitor, OnlineMonitor, Trace, parse};

/// Equal values, with equal infinities equal.
fn same(a: f64, b: f64) -> bool {
    a == b || (a.is_nan() && b.is_nan())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn offline_truncated_matches_the_definition(phi in formula(4, 8), tr in trace(40)) {
        let m = Monitor::new(&phi, &SIGNALS).unwrap();
        let got = m.robustness(&columns(&tr), Mode::Truncated).unwrap();
        prop_assert_eq!(got.len(), tr[0].len());
        for (t, &v) in got.iter().enumerate() {
            let want = rho(&phi, &tr, t);
            prop_assert!(same(v, want), "t={} got {} want {} for {}", t, v, want, phi);
        }
    }

    #[test]
    fn satisfaction_matches_the_boolean_definition(phi in formula(4, 8), tr in trace(40)) {
        let m = Monitor::new(&phi, &SIGNALS).unwrap();
        let got = m.satisfied(&columns(&tr), Mode::Truncated).unwrap();
        let rob = m.robustness(&columns(&tr), Mode::Truncated).unwrap();
        for (t, &s) in got.iter().enumerate() {
            prop_assert_eq!(s, sat(&phi, &tr, t), "t={} for {}", t, phi);
            // The sign of the robustness decides wherever it is not zero.
            if rob[t] > 0.0 { prop_assert!(s) }
            if rob[t] < 0.0 { prop_assert!(!s) }
        }
    }

    #[test]
    fn strict_is_the_defined_prefix_of_truncated(phi in formula(3, 6), tr in trace(40)) {
        let m = Monitor::new(&phi, &SIGNALS).unwrap();
        let cols = columns(&tr);
        let full = m.robustness(&cols, Mode::Truncated).unwrap();
        let n = tr[0].len() as u64;
        match m.robustness(&cols, Mode::Strict) {
            Err(Error::Unbounded { .. }) => prop_assert!(!phi.is_bounded_future()),
            Ok(strict) => {
                prop_assert_eq!(strict.len() as u64, n - m.horizon());
                prop_assert_eq!(&strict[..], &full[..strict.len()]);
            }
            Err(Error::TraceTooShort { .. }) => prop_assert!(n <= m.horizon()),
            Err(e) => prop_assert!(false, "unexpected error {e}"),
        }
    }

    #[test]
    fn value_at_t_equals_the_signal_at_t(phi in formula(3, 6), tr in trace(30)) {
        let m = Monitor::new(&phi, &SIGNALS).unwrap();
        let cols = columns(&tr);
        let full = m.robustness(&cols, Mode::Truncated).unwrap();
        let sats = m.satisfied(&cols, Mode::Truncated).unwrap();
        for t in 0..tr[0].len() {
            // Values, not bits: the two evaluations may break ties between 0 and -0 differently.
            prop_assert_eq!(m.robustness_at(&cols, t as u64, Mode::Truncated).unwrap(), full[t]);
            prop_assert_eq!(m.satisfied_at(&cols, t as u64, Mode::Truncated).unwrap(), sats[t]);
            let (rho, sat) = m.judge_at(&cols, t as u64, Mode::Truncated).unwrap();
            prop_assert!(same(rho, full[t]));
            prop_assert_eq!(sat, sats[t]);
            let strict = m.robustness_at(&cols, t as u64, Mode::Strict);
            prop_assert_eq!(strict.is_ok(), t as u64 + m.horizon() < tr[0].len() as u64);
        }
    }

    #[test]
    fn the_past_form_at_t_is_the_formula_at_t_minus_the_horizon(phi in formula(3, 6), tr in trace(40)) {
        let past = match phi.pastify() {
            Ok(p) => p,
            // Until and unbounded future operators have no past form; the error names them.
            Err(Error::Pastify { .. } | Error::Unbounded { .. }) => return Ok(()),
            Err(e) => return Err(TestCaseError::fail(format!("unexpected error {e}"))),
        };
        prop_assert_eq!(past.horizon(), 0, "{}", past);
        // In the parser's normal form: the printed past form parses back to it.
        prop_assert_eq!(&stl::parse(&past.to_string()).unwrap(), &past);
        let cols = columns(&tr);
        let n = tr[0].len();
        let h = phi.horizon() as usize;
        // Before `h + past_horizon` a past window of the past form also sees the warm-up
        // values of its operand (times before the original's first sample), as RTAMT's does.
        let from = phi.past_horizon().saturating_add(phi.horizon()).min(n as u64) as usize;
        let now = Monitor::new(&past, &SIGNALS).unwrap().robustness(&cols, Mode::Truncated).unwrap();
        let rob = Monitor::new(&phi, &SIGNALS).unwrap().robustness(&cols, Mode::Truncated).unwrap();
        for t in from..n {
            prop_assert!(same(now[t], rob[t - h]), "t={} past {} original {} for {} -> {}", t, now[t], rob[t - h], phi, past);
        }
        // Online, the past form gives one verdict per sample, with the sample.
        let mut online = OnlineMonitor::new(&past, &SIGNALS).unwrap();
        for j in 0..n {
            let sample: Vec<f64> = tr.iter().map(|c| c[j]).collect();
            let v = online.push(&sample).unwrap();
            prop_assert_eq!(v.len(), 1);
            prop_assert!(same(v[0].robustness, now[j]));
        }
    }

    #[test]
    fn online_gives_the_offline_values_on_time(phi in formula(4, 8), tr in trace(40)) {
        let m = Monitor::new(&phi, &SIGNALS).unwrap();
        let cols = columns(&tr);
        let rob = m.robustness(&cols, Mode::Truncated).unwrap();
        let sats = m.satisfied(&cols, Mode::Truncated).unwrap();
        if !phi.is_bounded_future() {
            // The rest of the trace is not a bounded wait: refused, naming the operator.
            let refused = matches!(OnlineMonitor::new(&phi, &SIGNALS), Err(Error::Unbounded { .. }));
            prop_assert!(refused);
            return Ok(());
        }
        let mut online = OnlineMonitor::new(&phi, &SIGNALS).unwrap();
        let mut verdicts = Vec::new();
        for j in 0..tr[0].len() {
            let sample: Vec<f64> = tr.iter().map(|c| c[j]).collect();
            verdicts.extend_from_slice(online.push(&sample).unwrap());
            // Every verdict whose window is complete has been given.
            let due = (j as u64 + 1).saturating_sub(m.horizon());
            prop_assert!(verdicts.len() as u64 >= due, "after sample {} only {} verdicts", j, verdicts.len());
        }
        verdicts.extend_from_slice(online.finish());
        prop_assert_eq!(verdicts.len(), rob.len());
        for (k, v) in verdicts.iter().enumerate() {
            prop_assert_eq!(v.t, k as u64);
            // Values, not bits: the deque and block algorithms may pick 0 or -0 on ties.
            prop_assert!(same(v.robustness, rob[k]), "t={} online {} offline {} for {}", k, v.robustness, rob[k], phi);
            prop_assert_eq!(v.satisfied, sats[k]);
        }
    }
}

#[test]
fn zero_robustness_is_decided_by_the_comparison() {
    let tr = Trace::new().with("x", vec![0.0, 1.0]).unwrap();
    let at0 = |text: &str| {
        let f = parse(text).unwrap();
        (
            f.robustness_at(&tr, 0, Mode::Truncated).unwrap(),
            f.satisfied_at(&tr, 0, Mode::Truncated).unwrap(),
        )
    };
    assert_eq!(at0("x >= 0"), (0.0, true));
    assert_eq!(at0("x > 0"), (0.0, false));
    assert_eq!(at0("x <= 0"), (0.0, true));
    assert_eq!(at0("x < 0"), (0.0, false));
    assert!(at0("!(x > 0)").1);
    assert!(!at0("!(x >= 0)").1);
    assert_eq!(at0("G[0,1] (x >= 0)"), (0.0, true));
    assert_eq!(at0("F[0,1] (x > 1)"), (0.0, false));
    assert_eq!(at0("x"), (0.0, true)); // a region holds on its boundary
}

#[test]
fn empty_windows_follow_rtamt() {
    let tr = Trace::new().with("x", vec![1.0, 2.0, 3.0]).unwrap();
    let sig = |text: &str| parse(text).unwrap().robustness(&tr, Mode::Truncated).unwrap();
    assert_eq!(sig("F[1,2] (x >= 0)"), vec![3.0, 3.0, f64::NEG_INFINITY]);
    assert_eq!(sig("G[2,5] (x >= 0)"), vec![3.0, f64::INFINITY, f64::INFINITY]);
    assert_eq!(sig("(x >= 0) U[2,3] (x >= 2)"), vec![1.0, f64::NEG_INFINITY, f64::NEG_INFINITY]);
}

#[test]
fn until_requires_the_left_side_at_the_witness() {
    // q holds at t = 1 where p fails: the paper's until is false, RTAMT's would be true.
    let tr = Trace::new().with("p", vec![1.0, -1.0]).unwrap().with("q", vec![-1.0, 1.0]).unwrap();
    let f = parse("(p >= 0) U[1,1] (q >= 0)").unwrap();
    assert_eq!(f.robustness_at(&tr, 0, Mode::Strict).unwrap(), -1.0);
    // ... and the identity with RTAMT's reading holds.
    let rtamt_style = parse("(p >= 0) U[1,1] ((p >= 0) & (q >= 0))").unwrap();
    assert_eq!(rtamt_style.robustness_at(&tr, 0, Mode::Strict).unwrap(), -1.0);
}

#[test]
fn strict_mode_reports_a_short_trace() {
    let tr = Trace::new().with("x", vec![1.0; 10]).unwrap();
    let f = parse("G[0,10] (x >= 0)").unwrap();
    let err = f.robustness(&tr, Mode::Strict).unwrap_err();
    assert!(matches!(err, Error::TraceTooShort { horizon: 10, len: 10, .. }), "{err}");
    assert!(err.to_string().contains("truncated mode"), "{err}");
    let err = f.robustness_at(&tr, 0, Mode::Strict).unwrap_err();
    assert!(matches!(err, Error::TraceTooShort { t: 0, needed_last: 10, .. }));
    assert_eq!(f.robustness(&tr, Mode::Truncated).unwrap().len(), 10);
    assert!(matches!(
        f.robustness_at(&tr, 10, Mode::Truncated),
        Err(Error::TimeOutOfRange { t: 10, len: 10 })
    ));
}

#[test]
fn unknown_signals_get_a_suggestion_and_a_caret() {
    let src = "G[0,5] F[0,3] (chargr1 | charger2)";
    let f = parse(src).unwrap();
    let err = Monitor::new(&f, &["charger1", "charger2"]).unwrap_err();
    assert_eq!(err.to_string(), "unknown signal 'chargr1' (did you mean 'charger1'?)");
    assert_eq!(err.span().map(|s| &src[s.range()]), Some("chargr1"));
    assert!(err.render(src).ends_with("|                ^^^^^^^"), "{}", err.render(src));
    let err = Monitor::new(&parse("q >= 1").unwrap(), &["x", "y"]).unwrap_err();
    assert_eq!(err.to_string(), "unknown signal 'q' (the trace has: x, y)");
}

#[test]
fn bad_samples_are_errors_not_panics() {
    let f = parse("x >= 0").unwrap();
    let m = Monitor::new(&f, &["x", "y"]).unwrap();
    let nan = [0.0, f64::NAN];
    let err = m.robustness(&[&nan, &[0.0, 0.0]], Mode::Truncated).unwrap_err();
    assert_eq!(err.to_string(), "signal 'x' has the non-finite value NaN at sample 1");
    // An unread column may hold anything.
    assert!(m.robustness(&[&[0.0, 0.0], &nan], Mode::Truncated).is_ok());
    let err = m.robustness(&[&[0.0, 0.0], &[0.0]], Mode::Truncated).unwrap_err();
    assert!(matches!(err, Error::LengthMismatch { len: 1, expected: 2, .. }));
    let err = m.robustness(&[&[0.0]], Mode::Truncated).unwrap_err();
    assert!(matches!(err, Error::SampleWidth { got: 1, expected: 2 }));
    // Arithmetic that overflows to inf - inf is reported, not turned into NaN.
    let f = parse("1e300 * x >= 1e300 * y").unwrap();
    let m = Monitor::new(&f, &["x", "y"]).unwrap();
    let err = m.robustness(&[&[1e10], &[1e10]], Mode::Truncated).unwrap_err();
    assert!(matches!(err, Error::Overflow { t: 0, .. }), "{err}");
}

#[test]
fn online_overflow_names_the_predicate_that_overflowed() {
    // Inside a fold of predicates (the online monitor's fast path) and under a window.
    for text in ["x >= 0 | 1e300 * x >= 1e300 * y", "F[0,3] (x >= 0 & 1e300 * x >= 1e300 * y)"] {
        let f = parse(text).unwrap();
        let mut m = OnlineMonitor::new(&f, &["x", "y"]).unwrap();
        assert!(m.push(&[1.0, 2.0]).is_ok());
        let err = m.push(&[1e10, 1e10]).unwrap_err();
        let Error::Overflow { span, t } = err else { panic!("{err}") };
        assert_eq!((t, &text[span.start..span.start + 5]), (1, "1e300"), "{text}");
        // The trace has ended.
        assert!(matches!(m.push(&[0.0, 0.0]), Err(Error::Finished)));
    }
}

#[test]
fn folds_of_windows_in_step_agree_with_the_offline_monitor() {
    // Children with equal delays (the online fold's queue-free path) and unequal ones.
    let texts = [
        "G[0,3] (x >= 0) & F[1,3] (y >= 0) & !G[2,3] (x > y)",
        "historically[0,4] (x >= 0) | once (y > 1) | rise (x > y)",
        "G[0,3] (x >= 0) & F[0,5] (y >= 0)",
        "prev (x >= 1) & fall (y <= 0) -> next (x < 2)",
    ];
    let mut state = 12_345u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 11) % 9) as f64 / 2.0 - 2.0
    };
    let n = 200;
    let x: Vec<f64> = (0..n).map(|_| next()).collect();
    let y: Vec<f64> = (0..n).map(|_| next()).collect();
    for text in texts {
        let f = parse(text).unwrap();
        let want = Monitor::new(&f, &["x", "y"]).unwrap().robustness(&[&x, &y], Mode::Truncated);
        let mut m = OnlineMonitor::new(&f, &["x", "y"]).unwrap();
        let mut got = Vec::new();
        for k in 0..n {
            got.extend(m.push(&[x[k], y[k]]).unwrap().iter().map(|v| v.robustness));
        }
        got.extend(m.finish().iter().map(|v| v.robustness));
        assert_eq!(got, want.unwrap(), "{text}");
    }
}

#[test]
fn online_monitor_refuses_bad_samples_and_late_pushes() {
    let f = parse("F[0,2] (x >= 1)").unwrap();
    let mut m = OnlineMonitor::new(&f, &["x"]).unwrap();
    assert!(matches!(m.push(&[1.0, 2.0]), Err(Error::SampleWidth { got: 2, expected: 1 })));
    assert!(matches!(m.push(&[f64::INFINITY]), Err(Error::NonFiniteSample { index: 0, .. })));
    assert_eq!(m.samples(), 0);
    assert!(m.push(&[0.0]).unwrap().is_empty());
    let rest = m.finish().to_vec();
    assert_eq!(rest.len(), 1);
    assert_eq!(rest[0].robustness, -1.0);
    assert!(m.finish().is_empty());
    assert!(matches!(m.push(&[0.0]), Err(Error::Finished)));
}

#[test]
fn online_memory_stays_bounded_on_a_long_trace() {
    // A long trace through a formula with every operator: the monitor keeps up (one verdict
    // per sample once the horizon is reached) and its queues do not grow with the trace.
    let f = parse("G[0,20] F[0,10] ((x >= 0) U[2,7] (y >= 0)) & !(x > 3) -> (x <= y)").unwrap();
    let mut m = OnlineMonitor::new(&f, &["x", "y"]).unwrap();
    let mut count = 0u64;
    for j in 0..200_000u64 {
        let x = ((j * 7919) % 13) as f64 - 6.0;
        let y = ((j * 104_729) % 11) as f64 - 5.0;
        count += m.push(&[x, y]).unwrap().len() as u64;
        assert!(count + f.horizon() > j);
    }
    let debug = format!("{m:?}");
    // Debug output lists every buffered value; bounded state keeps it small.
    assert!(debug.len() < 20_000, "state grew to {} bytes of debug output", debug.len());
}

#[test]
fn online_window_that_starts_past_the_end_is_empty() {
    // Regression: a window whose start lies past the last sample evicted only one stale
    // sample and reported it instead of the empty window's -inf.
    let f = parse("F[5,5] (x > 0)").unwrap();
    let mut m = OnlineMonitor::new(&f, &["x"]).unwrap();
    assert!(m.push(&[-1.0]).unwrap().is_empty());
    assert!(m.push(&[-2.0]).unwrap().is_empty());
    let v: Vec<f64> = m.finish().iter().map(|v| v.robustness).collect();
    assert_eq!(v, vec![f64::NEG_INFINITY, f64::NEG_INFINITY]);
    let mut m = OnlineMonitor::new(&parse("G[3,6] (x > 0)").unwrap(), &["x"]).unwrap();
    for x in [1.0, 2.0, 3.0, 4.0, 5.0] {
        m.push(&[x]).unwrap();
    }
    let v: Vec<f64> = m.finish().iter().map(|v| v.robustness).collect();
    assert_eq!(v, vec![4.0, 5.0, f64::INFINITY, f64::INFINITY, f64::INFINITY]);
}

#[test]
fn a_monitor_reused_on_traces_of_other_lengths_gives_fresh_results() {
    // The offline monitor keeps work buffers between calls; they must never leak values.
    let f = parse("G[0,3] F[1,4] (x >= 0) U[0,2] (y <= x)").unwrap();
    let m = Monitor::new(&f, &["x", "y"]).unwrap();
    let trace = |n: usize, k: u64| -> Vec<Vec<f64>> {
        (0..2)
            .map(|c| (0..n).map(|i| (((i as u64 * 31 + c * 7 + k) % 9) as f64) - 4.0).collect())
            .collect()
    };
    for (n, k) in [(50, 1), (7, 2), (300, 3), (1, 4), (50, 1)] {
        let tr = trace(n, k);
        let reused = m.robustness(&columns(&tr), Mode::Truncated).unwrap();
        let fresh = Monitor::new(&f, &["x", "y"])
            .unwrap()
            .robustness(&columns(&tr), Mode::Truncated)
            .unwrap();
        assert_eq!(reused, fresh, "n = {n}");
        let clone = m.clone().satisfied(&columns(&tr), Mode::Truncated).unwrap();
        assert_eq!(clone, m.satisfied(&columns(&tr), Mode::Truncated).unwrap());
    }
}

/// A monitor over two columns of the same name would read whichever comes first: refused.
#[test]
fn a_name_given_twice_is_refused() {
    let f = stl::parse("x > 0").unwrap();
    let err = stl::Monitor::new(&f, &["x", "y", "x"]).unwrap_err();
    assert_eq!(err, stl::Error::DuplicateSignal { name: "x".into() });
    assert_eq!(err.to_string(), "signal 'x' is given twice");
    assert!(stl::Monitor::new(&f, &["x", "y"]).is_ok());
}

#[test]
fn online_verdicts_at_zero_robustness_follow_the_comparison() {
    // One tree carries robustness and satisfaction (satisfaction breaks the robustness's
    // ties): where every value is exactly 0, only the comparisons decide.
    let x = [0.0, 0.0, 0.0, 0.0, 0.0];
    for (text, want) in [
        ("F[0,2] (x > 0)", false),
        ("F[0,2] (x >= 0)", true),
        ("G[0,2] (x > 0 | x >= 0)", true),
        ("G[0,2] (x > 0 & x >= 0)", false),
        ("!F[0,2] (x > 0)", true),
        ("(x >= 0) U[1,2] (x > 0)", false),
        ("(x > 0) U[0,2] (x <= 0)", false), // p is asked at t' too (docs/stl.md)
        ("once[0,2] (x < 0) | historically (x <= 0)", true),
    ] {
        let f = parse(text).unwrap();
        let mut m = OnlineMonitor::new(&f, &["x"]).unwrap();
        let mut verdicts = Vec::new();
        for v in x {
            verdicts.extend_from_slice(m.push(&[v]).unwrap());
        }
        verdicts.extend_from_slice(m.finish());
        let tr = Trace::new().with("x", x.to_vec()).unwrap();
        let (rho, sat) = (
            f.robustness(&tr, Mode::Truncated).unwrap(),
            f.satisfied(&tr, Mode::Truncated).unwrap(),
        );
        assert_eq!(verdicts.len(), x.len(), "{text}");
        assert_eq!((verdicts[0].robustness, verdicts[0].satisfied), (0.0, want), "{text}");
        for v in &verdicts {
            let t = v.t as usize;
            assert_eq!((v.robustness, v.satisfied), (rho[t], sat[t]), "{text} at {t}");
        }
    }
}

#[test]
fn arithmetic_that_is_not_a_number_is_an_error_in_both_semantics() {
    let tr = Trace::new().with("x", vec![4.0, -1.0, 9.0]).unwrap();
    let f = parse("sqrt(x) >= 1").unwrap();
    for mode in [Mode::Truncated, Mode::Strict] {
        let rho = f.robustness(&tr, mode);
        let sat = f.satisfied(&tr, mode);
        assert!(matches!(rho, Err(Error::Overflow { t: 1, .. })), "{rho:?}");
        assert!(matches!(sat, Err(Error::Overflow { t: 1, .. })), "{sat:?}");
    }
    let mut m = OnlineMonitor::new(&f, &["x"]).unwrap();
    assert_eq!(m.push(&[4.0]).unwrap().len(), 1);
    assert!(matches!(m.push(&[-1.0]), Err(Error::Overflow { t: 1, .. })));
}

#[test]
fn overflow_is_an_error_for_the_verdict_as_for_the_robustness() {
    // Equal infinite sides of an overflow: the offline monitor's affine branch of one column
    // against another and its general branch, the same at one time (`*_at`, which evaluate
    // a slice of the trace and must name the sample in the trace's numbering), and the
    // online monitor's predicate folds. A Boolean verdict would be a silent `true` or
    // `false` where the robustness has no value. (A column against a constant cannot give
    // NaN: constants are finite.)
    let x = vec![1.0, 1e10, 2.0];
    let tr = Trace::new().with("x", x.clone()).unwrap().with("y", x.clone()).unwrap();
    let texts = [
        "G[0,2] (1e300 * x >= 1e300 * y)",
        "G[0,2] (1e300 * x <= 1e300 * y)",
        "G[0,2] (1e300 * x > 1e300 * y | x >= 5)",
        "G[0,2] (1e300 * x - 1e300 * y >= 0)",
        "G[0,2] (exp(x) >= exp(y))",
        "G[0,1] (1e300 * x >= 1e300 * y & F[0,1] (y >= 0))",
    ];
    for text in texts {
        let f = parse(text).unwrap();
        for mode in [Mode::Truncated, Mode::Strict] {
            let rho = f.robustness(&tr, mode);
            let sat = f.satisfied(&tr, mode);
            assert!(matches!(rho, Err(Error::Overflow { t: 1, .. })), "{text}: {rho:?}");
            assert!(matches!(sat, Err(Error::Overflow { t: 1, .. })), "{text}: {sat:?}");
        }
        let m = Monitor::new(&f, &["x", "y"]).unwrap();
        let cols = [&x[..], &x[..]];
        let at = [
            m.robustness_at(&cols, 1, Mode::Truncated).map(|_| ()),
            m.satisfied_at(&cols, 1, Mode::Truncated).map(|_| ()),
            m.judge_at(&cols, 1, Mode::Truncated).map(|_| ()),
        ];
        for got in at {
            assert!(matches!(got, Err(Error::Overflow { t: 1, .. })), "{text}: {got:?}");
        }
        let mut m = OnlineMonitor::new(&f, &["x", "y"]).unwrap();
        assert!(m.push(&[1.0, 1.0]).is_ok(), "{text}");
        let err = m.push(&[1e10, 1e10]).unwrap_err();
        assert!(matches!(err, Error::Overflow { t: 1, .. }), "{text}: {err}");
    }
    // Dense time names the time, not an index into its merged grid.
    let m = Monitor::new(&parse("1e300 * x >= 1e300 * y").unwrap(), &["x", "y"]).unwrap();
    let x = stl::DenseSignal { times: vec![0.0, 2.5], values: vec![1.0, 1e10] };
    let y = stl::DenseSignal { times: vec![0.0, 1.0, 2.5], values: vec![1.0, 2.0, 1e10] };
    let err = m.dense_robustness(&[x, y], 1.0).unwrap_err();
    assert!(matches!(err, Error::DenseOverflow { time: 2.5, .. }), "{err}");
    assert!(err.to_string().contains("at time 2.5"), "{err}");
    // One side alone overflowing is a verdict: an infinite robustness, no error.
    let f = parse("G[0,2] (1e300 * x >= 0)").unwrap();
    assert_eq!(f.satisfied(&tr, Mode::Truncated).unwrap(), vec![true; 3]);
}

#[test]
fn dense_windows_enter_and_leave_at_their_own_change_points() {
    use stl::DenseSignal;
    // 0.9 - 0.2 + 0.2 rounds below 0.9: a window test in another form than the change points'
    // once dropped the value 5 on [0.7, 0.9).
    let x = DenseSignal { times: vec![0.0, 0.9, 5.9], values: vec![0.0, 5.0, 0.0] };
    for (text, at, want) in [("F[0,200] (x >= 1)", 0.8, 4.0), ("O[0,200] (x >= 1)", 6.0, 4.0)] {
        let m = Monitor::new(&parse(text).unwrap(), &["x"]).unwrap();
        let rho = m.dense_robustness(std::slice::from_ref(&x), 1e-3).unwrap();
        let k = rho.times.iter().rposition(|&t| t <= at).unwrap();
        assert_eq!(rho.values[k], want, "{text} at {at}: {rho:?}");
    }
    // A signal the formula does not read may be empty.
    let m = Monitor::new(&parse("x >= 1").unwrap(), &["x", "y"]).unwrap();
    let none = DenseSignal { times: vec![], values: vec![] };
    assert_eq!(m.dense_robustness(&[x, none], 1.0).unwrap().values, vec![-1.0, 4.0, -1.0]);
}

#[test]
fn pastify_never_turns_a_bound_into_no_bound() {
    // The once waits 2 steps for the eventually beside it: 4294967293 + 2 would be
    // 4294967295, which means "no upper bound".
    let f = parse("F[0,2] (y >= 0) & once[0,4294967293] (x >= 0)").unwrap();
    assert!(matches!(f.pastify(), Err(Error::Pastify { .. })), "{:?}", f.pastify());
    let open = parse("F[0,2] (y >= 0) & once[3,inf] (x >= 0)").unwrap().pastify().unwrap();
    assert!(format!("{open}").contains("inf"), "{open}");
}

/// Whether `phi` has no until, since or unless: operators whose dense reading (RTAMT's) is
/// not the discrete one even on unit-spaced samples.
fn windows_only(phi: &stl::Formula) -> bool {
    use stl::FormulaKind as K;
    let here = !matches!(phi.kind, K::Until(..) | K::Since(..) | K::Unless(..));
    let mut below = true;
    phi.for_each_child(|c| below &= windows_only(c));
    here && below
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    /// On samples one unit apart, dense time is discrete time: a window's segments are the
    /// samples its discrete window reads. Compared wherever the discrete windows lie inside
    /// the trace (dense time holds the last value for ever, truncated time cuts there), by
    /// value (the two may break ties between 0 and -0 differently).
    #[test]
    fn dense_time_on_unit_samples_is_discrete_time(phi in formula(4, 6), tr in trace(40)) {
        prop_assume!(windows_only(&phi) && phi.is_bounded_future());
        let m = Monitor::new(&phi, &SIGNALS).unwrap();
        let discrete = m.robustness(&columns(&tr), Mode::Truncated).unwrap();
        let n = tr[0].len();
        let dense: Vec<stl::DenseSignal<f64>> = tr
            .iter()
            .map(|values| stl::DenseSignal { times: (0..n).map(|t| t as f64).collect(), values: values.clone() })
            .collect();
        let got = m.dense_robustness(&dense, 1.0).unwrap();
        prop_assert!(got.times.windows(2).all(|w| w[0] < w[1]), "{:?}", got.times);
        prop_assert!(got.values.windows(2).all(|w| !same(w[0], w[1])), "not compressed: {:?}", got);
        let defined = (n as u64).saturating_sub(m.horizon()) as usize;
        for (t, &want) in discrete.iter().enumerate().take(defined) {
            let k = got.times.iter().rposition(|&s| s <= t as f64).unwrap();
            prop_assert!(same(got.values[k], want), "t={} dense {} discrete {} for {}", t, got.values[k], want, phi);
        }
    }
}
