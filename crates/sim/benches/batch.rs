//! The batched step: `Batch::step` over N environments of case 1 with the exact shield and a
//! random policy, on 1 and 2 threads.
//!
//! Run: `cargo bench -p sim --bench batch`.

use std::hint::black_box;
use std::sync::Arc;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use shield::Mode;
use sim::Scenario;
use sim::batch::{Batch, Outputs};

fn bench(c: &mut Criterion) {
    let sc = Arc::new(Scenario::preset("case1").expect("preset"));
    let mut group = c.benchmark_group("batch_step");
    for (n, threads) in [(1usize, 1usize), (4096, 1), (4096, 2)] {
        let mut b = Batch::new(Arc::clone(&sc), n, Mode::Exact, 0, threads).expect("batch");
        let mut out = Outputs::for_batch(&b);
        b.reset(Some(0), &mut out.obs).expect("reset");
        // Uniform-in-disc actions, fixed per env (the random policy's cost is not the point).
        let actions: Vec<f64> = (0..n)
            .flat_map(|i| {
                let a = i as f64 * 2.399_963;
                let r = 0.2 * ((i % 97) as f64 / 97.0).sqrt();
                [r * a.cos(), r * a.sin()]
            })
            .collect();
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(
            BenchmarkId::new(format!("{threads}_threads"), n),
            &n,
            |bench, _| {
                bench.iter(|| {
                    b.step(&actions, out.buffers(false)).expect("step");
                    black_box(&out.obs);
                })
            },
        );
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
