//! The two case studies (the presets of `docs/DESIGN.md` §5.2) as shield inputs, and a
//! closed-loop episode runner.

#![allow(dead_code, unreachable_pub)]

use shield::{Config, Mode, Region, Shape, Shield, TargetState, Vec2};
use stl::{Mode as EndMode, Monitor};

pub struct Case {
    pub spec: &'static str,
    pub regions: Vec<Region>,
    pub starts: Vec<Vec2>,
    pub horizon: i64,
}

fn disc(name: &str, r: f64, v: f64) -> Region {
    Region { name: name.into(), shape: Shape::Disc { radius: r }, v_max: v, envelope: None }
}

pub fn case1() -> Case {
    Case {
        spec: "G[0,210] F[0,90] (charger1 | charger2)",
        regions: vec![disc("charger1", 0.5, 0.03), disc("charger2", 0.5, 0.03)],
        starts: vec![Vec2::new(1.0, 1.5), Vec2::new(8.5, 9.0)],
        horizon: 300,
    }
}

pub fn case2() -> Case {
    Case {
        spec: "F[0,60] G[0,10] target1 & F[150,180] G[0,10] target2 & G[0,190] F[0,110] charger",
        regions: vec![
            disc("target1", 0.6, 0.01),
            disc("target2", 0.6, 0.01),
            disc("charger", 0.5, 0.015),
        ],
        starts: vec![Vec2::new(3.0, 7.0), Vec2::new(7.0, 3.0), Vec2::new(8.0, 5.0)],
        horizon: 300,
    }
}

pub fn shield(case: &Case, mode: Mode) -> Shield {
    let spec = stl::parse(case.spec).unwrap();
    Shield::new(&spec, case.regions.clone(), Config::new(0.2, 0.04).with_mode(mode)).unwrap()
}

/// A finished episode: every agent position and region centre, and the barrier at each step.
pub struct Episode {
    pub agent: Vec<Vec2>,
    pub centres: Vec<Vec<Vec2>>,
    pub barrier: Vec<f64>,
    pub feasible: Vec<bool>,
    /// One line per step, for failure messages.
    pub log: Vec<String>,
}

/// What moves the world each step: given the shield (after filtering), the agent position, the
/// executed action and the centres, returns the disturbance and each target's displacement.
pub type Nature<'a> = dyn FnMut(&Shield, Vec2, Vec2, &[Vec2], i64) -> (Vec2, Vec<Vec2>) + 'a;

/// The learner: given the shield (as the last step left it), the agent position, the region
/// centres and the time, its action.
pub type Policy<'a> = dyn FnMut(&Shield, Vec2, &[Vec2], i64) -> Vec2 + 'a;

pub fn run(
    case: &Case,
    shield: &mut Shield,
    x0: Vec2,
    policy: &mut Policy<'_>,
    nature: &mut Nature<'_>,
) -> Episode {
    let mut x = x0;
    let mut centres = case.starts.clone();
    let mut velocities = vec![Vec2::zeros(); centres.len()];
    shield.reset(x, &centres, 0).unwrap();
    let mut ep = Episode {
        agent: vec![x],
        centres: vec![centres.clone()],
        barrier: Vec::new(),
        feasible: Vec::new(),
        log: Vec::new(),
    };
    for t in 0..case.horizon {
        let targets: Vec<TargetState> = centres
            .iter()
            .zip(&velocities)
            .map(|(&position, &velocity)| TargetState { position, velocity })
            .collect();
        let u_rl = policy(shield, x, &centres, t);
        let report = shield.filter(x, u_rl, &targets, t).unwrap();
        ep.barrier.push(report.barrier);
        ep.feasible.push(report.feasible);
        ep.log.push(format!(
            "t={t} b={:.4} x=({:.3},{:.3}) event={:?} hits={:?} plan={:?}",
            report.barrier,
            x.x,
            x.y,
            report.event,
            report.hits,
            shield
                .plan()
                .iter()
                .map(|e| (e.task, e.region(), e.release, e.deadline))
                .collect::<Vec<_>>()
        ));
        assert!(
            report.action.norm() <= 0.2 * (1.0 + 1e-9),
            "action {:?} exceeds u_max",
            report.action
        );
        let (d, moves) = nature(shield, x, report.action, &centres, t);
        x += report.action + d;
        for ((c, v), m) in centres.iter_mut().zip(&mut velocities).zip(moves) {
            *c += m;
            *v = m;
        }
        ep.agent.push(x);
        ep.centres.push(centres.clone());
    }
    ep
}

/// The STL verdict at t = 0 on the real trajectory: each region's signal is its membership.
pub fn satisfied(case: &Case, ep: &Episode) -> (bool, f64) {
    let spec = stl::parse(case.spec).unwrap();
    let names: Vec<&str> = case.regions.iter().map(|r| r.name.as_str()).collect();
    let columns: Vec<Vec<f64>> = case
        .regions
        .iter()
        .enumerate()
        .map(|(k, r)| {
            ep.agent.iter().zip(&ep.centres).map(|(&x, cs)| r.shape.membership(cs[k], x)).collect()
        })
        .collect();
    let cols: Vec<&[f64]> = columns.iter().map(Vec::as_slice).collect();
    let m = Monitor::new(&spec, &names).unwrap();
    (
        m.satisfied_at(&cols, 0, EndMode::Strict).unwrap(),
        m.robustness_at(&cols, 0, EndMode::Strict).unwrap(),
    )
}

/// A small deterministic generator (tests must not depend on rand's stream stability).
pub struct Lcg(pub u64);

impl Lcg {
    pub fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in the disc of radius `r`.
    pub fn disc(&mut self, r: f64) -> Vec2 {
        let a = self.next() * std::f64::consts::TAU;
        let s = r * self.next().sqrt();
        Vec2::new(s * a.cos(), s * a.sin())
    }
}
