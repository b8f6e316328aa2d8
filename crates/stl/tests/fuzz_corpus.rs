//! The fuzz target's invariants (`fuzz/fuzz_targets/check.rs`) on the stable toolchain: every
//! seed of `fuzz/seeds/parse`, every prefix of each (where most errors are), and
//! deterministic mutations of them (bytes replaced, dropped, duplicated, tokens spliced in).
//! The libFuzzer run itself needs `cargo fuzz` (`fuzz/README.md`); this test keeps the
//! invariants checked in every CI run.

#[path = "../../../fuzz/fuzz_targets/check.rs"]
mod check;

use std::path::PathBuf;

fn corpus() -> Vec<Vec<u8>> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/seeds/parse");
    let mut seeds: Vec<(PathBuf, Vec<u8>)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|entry| {
            let path = entry.unwrap().path();
            let bytes = std::fs::read(&path).unwrap();
            (path, bytes)
        })
        .collect();
    seeds.sort();
    seeds.into_iter().map(|(_, b)| b).collect()
}

/// A small deterministic generator (the test must not depend on a crate's stream).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        self.0 >> 33
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const TOKENS: [&[u8]; 30] = [
    b"G[0,5] ",
    b"F[1,2] ",
    b" U[0,3] ",
    b" & ",
    b" | ",
    b" -> ",
    b"!",
    b"(",
    b")",
    b"[",
    b"]",
    b",",
    b" >= ",
    b" <= ",
    b"2*",
    b"-",
    b"1e308",
    b"x",
    b"\xe2\x89\xa5",
    b"\xff",
    b" S[1,4] ",
    b" W ",
    b" <-> ",
    b" xor ",
    b"sqrt(",
    b"pow(x, ",
    b"x * y",
    b" / ",
    b"G ",
    b"since ",
];

#[test]
fn the_seed_corpus_keeps_the_parser_invariants() {
    let seeds = corpus();
    assert!(seeds.len() >= 20, "the seed corpus has {} files", seeds.len());
    let (mut ok, mut errors) = (0, 0);
    for seed in &seeds {
        for end in 0..=seed.len() {
            check::parse_invariants(&seed[..end]);
        }
        match stl::parse_bytes(seed) {
            Ok(_) => ok += 1,
            Err(_) => errors += 1,
        }
    }
    // The corpus exercises both sides of the target.
    assert!(ok >= 5 && errors >= 5, "{ok} seeds parse, {errors} do not");
}

#[test]
fn mutations_of_the_corpus_keep_the_parser_invariants() {
    let seeds = corpus();
    let mut rng = Lcg(0x5eed);
    for _ in 0..20_000 {
        let mut input = seeds[rng.below(seeds.len())].clone();
        for _ in 0..=rng.below(3) {
            let at = rng.below(input.len() + 1);
            match rng.below(4) {
                0 if at < input.len() => input[at] = rng.next() as u8,
                1 if at < input.len() => {
                    input.remove(at);
                }
                2 => {
                    let token = TOKENS[rng.below(TOKENS.len())];
                    input.splice(at..at, token.iter().copied());
                }
                _ => {
                    let len = rng.below(8).min(input.len() - at.min(input.len()));
                    let copy: Vec<u8> = input[at..at + len].to_vec();
                    input.splice(at..at, copy);
                }
            }
        }
        check::parse_invariants(&input);
    }
}
