//! Fuzzes `stl::parse_bytes` on arbitrary bytes against the invariants of `check.rs`.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "check.rs"]
mod check;

fuzz_target!(|data: &[u8]| check::parse_invariants(data));
