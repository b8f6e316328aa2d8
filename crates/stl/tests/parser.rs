//! Parser: snapshots of every fixture in `fixtures/valid` (normalised text, horizon) and
//! `fixtures/invalid` (the rendered diagnostic), plus the inputs that must never crash.

mod common;

use proptest::prelude::*;
use stl::{MAX_DEPTH, MAX_PARENS, ParseErrorKind, parse, parse_bytes};

#[test]
fn valid_fixtures() {
    insta::glob!("fixtures/valid/*.stl", |path| {
        let src = std::fs::read_to_string(path).unwrap();
        let f = parse(&src).unwrap_or_else(|e| panic!("{}\n{}", path.display(), e.render(&src)));
        let printed = f.to_string();
        assert_eq!(parse(&printed).unwrap(), f, "printed form must parse back: {printed}");
        insta::assert_snapshot!(format!(
            "{src}\n=> {printed}\nhorizon: {}\nsignals: {:?}",
            f.horizon(),
            f.signals()
        ));
    });
}

#[test]
fn invalid_fixtures() {
    insta::glob!("fixtures/invalid/*.stl", |path| {
        let src = std::fs::read_to_string(path).unwrap();
        let err = parse(&src).expect_err("fixture must be rejected");
        assert!(src.is_char_boundary(err.span.start) && src.is_char_boundary(err.span.end));
        insta::assert_snapshot!(format!(
            "{src}\n---\n{}\nexpected: {:?}",
            err.render(&src),
            err.expected
        ));
    });
}

#[test]
fn precedence_is_as_documented() {
    let p = |s: &str| parse(s).unwrap().to_string();
    assert_eq!(p("a | b & c"), "a | b & c");
    assert_eq!(p("(a | b) & c"), "(a | b) & c");
    assert_eq!(p("a & b U[0,1] c"), "a & b U[0,1] c");
    assert_eq!(p("(a & b) U[0,1] c"), "(a & b) U[0,1] c");
    assert_eq!(p("a -> b -> c"), "a -> b -> c");
    assert_eq!(p("(a -> b) -> c"), "(a -> b) -> c");
    assert_eq!(p("!a & b"), "!a & b");
    assert_eq!(p("!x >= 0 & y"), "!(x >= 0) & y");
    assert_eq!(p("G[0,5] x >= 0 & y"), "G[0,5] (x >= 0) & y");
    assert_eq!(p("G[0,5] a U[0,1] b"), "G[0,5] a U[0,1] b");
    assert_eq!(p("G[0,5] (a U[0,1] b)"), "G[0,5] (a U[0,1] b)");
    assert_eq!(p("a U[0,1] b U[0,2] c"), "a U[0,1] b U[0,2] c");
    assert_eq!(p("(a U[0,1] b) U[0,2] c"), "(a U[0,1] b) U[0,2] c");
    assert_eq!(p("-x * 2 >= -3"), "-2 * x >= -3");
    let t = parse("a U[0,1] b U[0,2] c").unwrap();
    let stl::FormulaKind::Until(i, _, rhs) = &t.kind else { panic!("until at the root") };
    assert_eq!((i.lo, i.hi), (0, 1));
    assert!(matches!(rhs.kind, stl::FormulaKind::Until(..)), "U is right-associative");
}

#[test]
fn horizons() {
    let h = |s: &str| parse(s).unwrap().horizon();
    assert_eq!(h("x >= 0"), 0);
    assert_eq!(h("G[0,210] F[0,90] (charger1 | charger2)"), 300);
    assert_eq!(h("F[0,60] G[0,10] t1 & F[150,180] G[0,10] t2 & G[0,190] F[0,110] c"), 300);
    assert_eq!(h("(x >= 0) U[0,50] F[0,7] (y >= 0)"), 57);
    let max = u32::MAX - 1;
    assert_eq!(h(&format!("G[0,{max}] G[0,{max}] x")), 2 * u64::from(max));
    // u32::MAX is "no upper bound": as a bound it is refused, not taken for no interval.
    assert!(parse(&format!("F[0,{}] x", u32::MAX)).is_err());
    // rise and fall copy their operand: nesting them is bounded, not exponential.
    let e = parse(&format!("{}x", "rise ".repeat(40))).unwrap_err();
    assert!(matches!(e.kind, ParseErrorKind::TooLarge { .. }), "{e}");
}

fn nested(open: &str, close: &str, n: usize) -> String {
    format!("{}x >= 0{}", open.repeat(n), close.repeat(n))
}

#[test]
fn deep_nesting_is_an_error_not_a_stack_overflow() {
    // Run in a thread with a small stack: a recursion bug would overflow it.
    std::thread::Builder::new()
        .stack_size(1 << 20)
        .spawn(|| {
            for (src, limit) in [
                (nested("(", ")", 100_000), MAX_PARENS),
                (nested("!", "", 100_000), MAX_DEPTH),
                (nested("G[0,1] ", "", 100_000), MAX_DEPTH),
                (format!("{}x >= 0", "abs(".repeat(100_000)), MAX_DEPTH),
                (vec!["a"; 100_000].join(" -> "), MAX_DEPTH),
                (vec!["a"; 100_000].join(" U[0,1] "), MAX_DEPTH),
                (format!("{}x{} >= 0", "(-".repeat(100_000), ")".repeat(100_000)), MAX_PARENS),
            ] {
                let err = parse(&src).unwrap_err();
                assert_eq!(err.kind, ParseErrorKind::TooDeep { limit });
            }
            // A run of minus signs is not nesting.
            let f = parse(&format!("{}x >= 0", "-".repeat(100_001))).unwrap();
            assert_eq!(f.to_string(), "-x >= 0");
            // Within the limits, deep formulas parse, print, parse again and evaluate.
            assert!(parse(&nested("(", ")", MAX_PARENS)).is_ok());
            assert!(parse(&nested("(", ")", MAX_PARENS + 1)).is_err());
            let f = parse(&nested("!", "", MAX_DEPTH)).unwrap();
            assert!(parse(&nested("!", "", MAX_DEPTH + 1)).is_err());
            assert_eq!(f.depth(), MAX_DEPTH + 1);
            assert_eq!(parse(&f.to_string()).unwrap(), f);
            let tr = stl::Trace::new().with("x", vec![1.0, -1.0]).unwrap();
            assert_eq!(f.robustness(&tr, stl::Mode::Truncated).unwrap(), vec![1.0, -1.0]);
            let alternating: String =
                (0..MAX_PARENS - 1).map(|k| if k % 2 == 0 { "!(a & " } else { "(b | " }).collect();
            let f = parse(&format!("{alternating}c{}", ")".repeat(MAX_PARENS - 1))).unwrap();
            assert_eq!(parse(&f.to_string()).unwrap(), f);
            // Wide is fine: n-ary connectives and linear sums stay flat.
            let wide = vec!["a"; 100_000].join(" & ");
            assert_eq!(parse(&wide).unwrap().depth(), 2);
            let sum = format!("{} >= 0", vec!["x"; 100_000].join(" + "));
            assert!(parse(&sum).is_ok());
        })
        .unwrap()
        .join()
        .unwrap();
}

#[test]
fn invalid_utf8_is_reported_with_its_offset() {
    let err = parse_bytes(b"x >= \xff1").unwrap_err();
    assert_eq!(err.kind, ParseErrorKind::InvalidUtf8);
    assert_eq!((err.span.start, err.span.end), (5, 6));
    assert_eq!(err.to_string(), "formula text is not valid UTF-8 (at byte 5)");
    assert!(parse_bytes(b"G[0,1] (x >= 1)").is_ok());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn display_parses_back_to_the_same_tree(f in common::formula(5, 1_000_000)) {
        let printed = f.to_string();
        let back = parse(&printed).map_err(|e| TestCaseError::fail(e.render(&printed)))?;
        prop_assert_eq!(back, f, "printed: {}", printed);
    }

    #[test]
    fn arbitrary_text_never_panics(src in "\\PC{0,60}") {
        match parse(&src) {
            Ok(f) => prop_assert_eq!(parse(&f.to_string()).unwrap(), f),
            Err(e) => {
                prop_assert!(e.span.start <= e.span.end && e.span.end <= src.len());
                prop_assert!(src.is_char_boundary(e.span.start) && src.is_char_boundary(e.span.end));
                let _ = e.render(&src);
            }
        }
    }

    #[test]
    fn token_soup_never_panics(parts in prop::collection::vec(prop::sample::select(&[
        "G", "F", "U", "[", "]", ",", "(", ")", "!", "&", "|", "->", "x", "y", "1", "0", "2.5",
        "<=", ">=", "<", ">", "+", "-", "*", "/", "abs", "true", "always", "until", " ",
        "99999999999", "1e999",
    ][..]), 0..40)) {
        let src = parts.concat();
        if let Ok(f) = parse(&src) {
            prop_assert_eq!(parse(&f.to_string()).unwrap(), f);
        }
    }
}

#[test]
fn open_ended_intervals_and_the_rtamt_reading() {
    let p = |s: &str| parse(s).unwrap().to_string();
    assert_eq!(p("G[5,inf] x"), "G[5,inf] x");
    assert_eq!(p("G[0,inf] x"), "G x");
    assert!(!parse("F[2,inf] x").unwrap().is_bounded_future());
    assert_eq!(p("once[3,inf] x"), "once[3,inf] x");
    let rtamt = stl::ParseOptions { rtamt: true, ..Default::default() };
    let r = |s: &str| stl::parse_with(s, &rtamt).unwrap().to_string();
    // RTAMT's until leaves p out at the witness: the window moves one step back onto s_next q.
    assert_eq!(r("a until[2,5] b"), "a U[1,4] F[1,1] b");
    assert_eq!(r("a until[2,inf] b"), "a U[1,inf] F[1,1] b");
    assert_eq!(r("a until b"), "b | a U F[1,1] b");
    assert_eq!(r("a until[0,3] b"), "b | a U[0,2] F[1,1] b");
    assert_eq!(r("a since[0,0] b"), "b");
    assert_eq!(r("a unless[1,3] b"), "G[0,3] a | a U[0,2] F[1,1] b");
    assert!(stl::parse_with("a iff b", &rtamt).is_err());
}
