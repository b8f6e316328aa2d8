//! Offline robustness of the three benchmark formulas of `docs/BENCHMARKS.md` at N = 1e3 .. 1e6:
//! the two case-study specifications over plain signals, and a bounded until (`FORMULAS`).
//!
//! The online monitor on the same formulas and traces: every sample pushed, then `finish`.
//!
//! Run: `cargo bench -p stl --bench robustness`. The trace is deterministic (a small
//! xorshift generator), so runs compare across machines.

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use stl::{Mode, Monitor};

const FORMULAS: [(&str, &str); 3] = [
    ("a", "G[0,210] F[0,90] (x <= 1 | y >= 2)"),
    (
        "b",
        "F[0,60] G[0,10] (x >= 0) & F[150,180] G[0,10] (y >= 0) & G[0,190] F[0,110] (x - y <= 0.5)",
    ),
    ("c", "(x >= 0) U[0,50] (y >= 0)"),
];

/// Roughly standard-normal samples from a fixed seed.
fn signal(n: usize, mut state: u64) -> Vec<f64> {
    (0..n)
        .map(|_| {
            let mut sum = 0.0;
            for _ in 0..4 {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                sum += (state >> 11) as f64 / (1u64 << 53) as f64;
            }
            (sum - 2.0) * 1.732
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("robustness");
    group.sample_size(10);
    for n in [1_000usize, 10_000, 100_000, 1_000_000] {
        let x = signal(n, 0x9E37_79B9_7F4A_7C15);
        let y = signal(n, 0xD1B5_4A32_D192_ED03);
        group.throughput(Throughput::Elements(n as u64));
        for (name, text) in FORMULAS {
            let f = stl::parse(text).expect("benchmark formula parses");
            let m = Monitor::new(&f, &["x", "y"]).expect("binds");
            group.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
                b.iter(|| black_box(m.robustness(&[&x, &y], Mode::Truncated).expect("evaluates")))
            });
        }
    }
    group.finish();
    let mut group = c.benchmark_group("online");
    group.sample_size(10);
    let n = 100_000usize;
    let x = signal(n, 0x9E37_79B9_7F4A_7C15);
    let y = signal(n, 0xD1B5_4A32_D192_ED03);
    group.throughput(Throughput::Elements(n as u64));
    for (name, text) in FORMULAS {
        let f = stl::parse(text).expect("benchmark formula parses");
        group.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
            b.iter(|| {
                let mut m = stl::OnlineMonitor::new(&f, &["x", "y"]).expect("binds");
                let mut decided = 0;
                for (a, b) in x.iter().zip(&y) {
                    decided += m.push(&[*a, *b]).expect("pushes").len();
                }
                black_box(decided + m.finish().len())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
