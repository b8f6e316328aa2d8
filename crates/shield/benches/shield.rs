//! One shield step in each mode, the QP solvers on their own, and the sequence search of both
//! case studies with the targets at random positions.
//!
//! Run: `cargo bench -p shield --bench shield`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use shield::plan::World;
use shield::qp::{Constraint, clarabel, closed_form};
use shield::search::{Progress, search, task_events};
use shield::{Config, Mode, QpSolver, Region, Shape, Shield, TargetState, Vec2};

fn disc(name: &str, r: f64, v: f64) -> Region {
    Region { name: name.into(), shape: Shape::Disc { radius: r }, v_max: v, envelope: None }
}

fn case1() -> (&'static str, Vec<Region>, Vec<Vec2>) {
    (
        "G[0,210] F[0,90] (charger1 | charger2)",
        vec![disc("charger1", 0.5, 0.03), disc("charger2", 0.5, 0.03)],
        vec![Vec2::new(1.0, 1.5), Vec2::new(8.5, 9.0)],
    )
}

fn case2() -> (&'static str, Vec<Region>, Vec<Vec2>) {
    (
        "F[0,60] G[0,10] target1 & F[150,180] G[0,10] target2 & G[0,190] F[0,110] charger",
        vec![disc("target1", 0.6, 0.01), disc("target2", 0.6, 0.01), disc("charger", 0.5, 0.015)],
        vec![Vec2::new(3.0, 7.0), Vec2::new(7.0, 3.0), Vec2::new(8.0, 5.0)],
    )
}

fn steps(c: &mut Criterion) {
    let mut group = c.benchmark_group("shield_step");
    let (spec, regions, starts) = case1();
    let spec = stl::parse(spec).expect("spec");
    let targets: Vec<TargetState> = starts
        .iter()
        .map(|&position| TargetState { position, velocity: Vec2::new(0.03, 0.0) })
        .collect();
    // At t = 60 the barrier is on its reach branch, so the CBF-QP has a constraint in the action
    // and solves a QP (earlier, at t = 5, the floor decides and there is nothing to solve).
    let (x, t) = (Vec2::new(4.0, 4.0), 60);
    let modes = [
        ("exact", Mode::Exact, QpSolver::ClosedForm),
        ("cbf_qp_closed_form", Mode::CbfQp, QpSolver::ClosedForm),
        ("cbf_qp_clarabel", Mode::CbfQp, QpSolver::Clarabel),
        ("none", Mode::None, QpSolver::ClosedForm),
    ];
    for (name, mode, solver) in modes {
        let mut config = Config::new(0.2, 0.04).with_mode(mode);
        config.solver = solver;
        let mut sh = Shield::new(&spec, regions.clone(), config).expect("shield");
        sh.reset(x, &starts, 0).expect("reset");
        group.bench_function(name, |b| {
            b.iter(|| {
                black_box(
                    sh.filter(black_box(x), Vec2::new(-0.1, 0.15), &targets, t).expect("step"),
                )
            })
        });
    }
    group.finish();

    let mut group = c.benchmark_group("qp");
    let con = Constraint { a: Vec2::new(-4.0, 3.5), beta: 0.7 };
    let u_rl = Vec2::new(0.15, 0.1);
    group.bench_function("closed_form", |b| {
        b.iter(|| black_box(closed_form(black_box(u_rl), 0.2, 1e4, black_box(&con))))
    });
    group.bench_function("clarabel", |b| {
        b.iter(|| black_box(clarabel(black_box(u_rl), 0.2, 1e4, &[con]).expect("solves")))
    });
    group.finish();
}

fn searches(c: &mut Criterion) {
    let mut group = c.benchmark_group("sequence_search");
    for (name, (spec, regions, starts)) in [("case1", case1()), ("case2", case2())] {
        let spec = stl::parse(spec).expect("spec");
        let tasks = shield::compile(&spec, &regions).expect("tasks");
        let groups: Vec<_> =
            tasks.iter().enumerate().map(|(i, t)| task_events(t, i, Progress::start(t))).collect();
        // Targets at random positions in the 10 x 10 world, the agent within 3 m of the first.
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut uniform = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let configs: Vec<(Vec<Vec2>, Vec2)> = (0..64)
            .map(|_| {
                let cs: Vec<Vec2> =
                    starts.iter().map(|_| Vec2::new(10.0 * uniform(), 10.0 * uniform())).collect();
                let x = cs[0] + Vec2::new(3.0 * uniform() - 1.5, 3.0 * uniform() - 1.5);
                (cs, x)
            })
            .collect();
        let entry: Vec<Shape> = regions.iter().map(|r| r.shape).collect();
        let mut k = 0;
        group.bench_function(name, |b| {
            b.iter(|| {
                let (cs, x) = &configs[k % configs.len()];
                k += 1;
                let world = World::new(&regions, cs, 0.16, &entry);
                black_box(search(&groups, &world, *x, 0, &[]))
            })
        });
    }
    group.finish();
}

/// The exact shield's projection (`shield::exact::project`) on random instances of 2, 4 and
/// 6 constraints of every kind (inside and outside discs, boxes and rounded boxes, half-planes),
/// the input disc first; cycling through 256 instances of each size.
fn projections(c: &mut Criterion) {
    use shield::exact::{Constraint, Rounded, project};
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut group = c.benchmark_group("projection");
    for size in [2usize, 4, 6] {
        let instances: Vec<(Vec2, Vec<Constraint>)> = (0..256)
            .map(|_| {
                let mut cs = vec![Constraint::Within(Rounded::disc(Vec2::zeros(), 1.0))];
                while cs.len() < size {
                    let centre = Vec2::new(2.0 * uniform() - 1.0, 2.0 * uniform() - 1.0);
                    let set = Rounded {
                        centre,
                        half: Vec2::new(0.5 * uniform(), 0.5 * uniform()),
                        radius: 0.1 + 0.5 * uniform(),
                    };
                    cs.push(match (uniform() * 3.0) as u32 {
                        0 => Constraint::Within(set),
                        1 => Constraint::Outside(set),
                        _ => {
                            let a = uniform() * std::f64::consts::TAU;
                            Constraint::Below {
                                normal: Vec2::new(a.cos(), a.sin()),
                                offset: uniform() - 0.3,
                            }
                        }
                    });
                }
                (Vec2::new(2.0 * uniform() - 1.0, 2.0 * uniform() - 1.0), cs)
            })
            .collect();
        let mut k = 0;
        group.bench_function(format!("{size}_constraints"), |b| {
            b.iter(|| {
                let (p, cs) = &instances[k % instances.len()];
                k += 1;
                black_box(project(black_box(*p), cs))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, steps, searches, projections);
criterion_main!(benches);
