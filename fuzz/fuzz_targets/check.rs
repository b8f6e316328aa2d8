//! The invariants of `stl::parse_bytes` on arbitrary bytes, shared by the fuzz target
//! (`parse.rs`) and the test that runs the seed corpus and its mutations on the stable
//! toolchain (`crates/stl/tests/fuzz_corpus.rs`).
//!
//! * Errors: the span satisfies `start <= end <= input.len()`, both ends lie on `char`
//!   boundaries when the input is UTF-8, and `ParseError::render` does not panic.
//! * Successes: `Display` output parses back to an equal formula, and `horizon()` does not
//!   panic.

/// Panics when `stl::parse_bytes(data)` breaks one of the invariants above.
pub(crate) fn parse_invariants(data: &[u8]) {
    match stl::parse_bytes(data) {
        Err(err) => {
            let span = err.span;
            assert!(
                span.start <= span.end && span.end <= data.len(),
                "span {}..{} out of range for input of {} bytes",
                span.start,
                span.end,
                data.len()
            );
            match std::str::from_utf8(data) {
                Ok(src) => {
                    assert!(
                        src.is_char_boundary(span.start) && src.is_char_boundary(span.end),
                        "span {}..{} not on char boundaries of {src:?}",
                        span.start,
                        span.end
                    );
                    let _ = err.render(src);
                }
                Err(_) => {
                    // `render` clamps spans to the source, so a lossy decoding is fine here.
                    let src = String::from_utf8_lossy(data);
                    let _ = err.render(&src);
                }
            }
        }
        Ok(formula) => {
            let text = formula.to_string();
            match stl::parse(&text) {
                Ok(again) => assert_eq!(again, formula, "round trip changed the formula: {text:?}"),
                Err(e) => {
                    panic!("Display output {text:?} does not parse back: {e}\n{}", e.render(&text))
                }
            }
            let _ = formula.horizon();
        }
    }
}
