//! The same scene in other units and at other places (`docs/exact-shield.md`, "Numerics"):
//! every shipped scenario, moved a billion metres and written in micrometres or kilometres,
//! gives the same verdict on every episode as where it was, with and without the shield, and
//! the exact shield keeps every episode of a proven one satisfied without an infeasible step.

use std::path::Path;
use std::sync::Arc;

use shield::Mode;
use sim::{Env, Policy, Scenario};

/// Every shipped scenario's text, with its name.
fn shipped() -> Vec<(String, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let mut out: Vec<(String, String)> =
        sim::scenario::PRESETS.iter().map(|(n, t)| (n.to_string(), t.to_string())).collect();
    let mut files: Vec<_> = std::fs::read_dir(root.join("examples"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    for p in files {
        let name = p.file_stem().unwrap().to_string_lossy().into_owned();
        out.push((name, std::fs::read_to_string(&p).unwrap()));
    }
    out
}

/// Each episode's verdict and infeasible steps, for `episodes` episodes of each policy.
fn verdicts(text: &str, mode: Mode, episodes: u64) -> Vec<(bool, u64)> {
    let sc = Arc::new(Scenario::from_toml(text, "<transformed>", "t").expect("loads"));
    let mut env = Env::new(sc, mode).expect("env");
    let mut out = Vec::new();
    for (p, policy) in [Policy::Random, Policy::Goal, Policy::Adversarial].into_iter().enumerate() {
        for e in 0..episodes {
            env.reset(7, p as u64, e).expect("reset");
            loop {
                let u = policy.act(&mut env);
                if env.step(u).expect("step").1 {
                    break;
                }
            }
            let s = env.finish().expect("finish");
            out.push((s.satisfied, s.infeasible_steps));
        }
    }
    out
}

#[test]
fn every_shipped_scene_decides_the_same_in_any_unit_and_anywhere() {
    // (offset, scale): a billion metres away, micrometres, kilometres, a millionth, and moved
    // and scaled at once.
    let frames = [
        ([1e9, -1e9], 1.0),
        ([0.0, 0.0], 1e6),
        ([0.0, 0.0], 1e-3),
        ([0.0, 0.0], 1e-6),
        ([3e5, 2e5], 1e3),
    ];
    for (name, text) in shipped() {
        for mode in [Mode::Exact, Mode::None] {
            let base = verdicts(&text, mode, 6);
            if mode == Mode::Exact {
                assert!(base.iter().all(|&(ok, inf)| ok && inf == 0), "{name}: {base:?}");
            }
            for (offset, scale) in frames {
                let moved = sim::generate::transform(&text, offset, scale).unwrap();
                let got = verdicts(&moved, mode, 6);
                assert_eq!(got, base, "{name} {mode} at {offset:?} x {scale}");
            }
        }
    }
}

#[test]
fn transform_moves_and_scales_every_length() {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/examples/detour.toml"),
    )
    .unwrap();
    let moved = sim::generate::transform(&text, [1e9, 5.0], 1e3).unwrap();
    let (a, b) = (
        Scenario::from_toml(&text, "a", "a").unwrap(),
        Scenario::from_toml(&moved, "b", "b").unwrap(),
    );
    assert_eq!(b.world_min, a.world_min * 1e3 + shield::Vec2::new(1e9, 5.0));
    assert_eq!((b.u_max, b.d_max), (a.u_max * 1e3, a.d_max * 1e3));
    assert_eq!(b.targets[1].region.shape, shield::Shape::Disc { radius: 600.0 });
    assert_eq!(b.targets[0].motion.position(0), shield::Vec2::new(1e9 + 9e3, 4e3 + 5.0));
    // The loader's margin follows the scene: a thousand times larger, and more for the
    // coordinates' resolution a billion metres out.
    assert!(b.shield.margin > a.shield.margin * 1e3, "{} {}", b.shield.margin, a.shield.margin);
}

/// The findings of the issue on the guarantee in floating point: `detour.toml` without its
/// disturbance, written in micrometres or moved a billion metres, lost 1,904 and 1,924 of
/// 2,000 episodes under the goal policy (and the second 107,978 infeasible steps). Now none.
#[test]
fn detour_without_disturbance_in_micrometres_or_far_out_keeps_every_episode() {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/examples/detour.toml"),
    )
    .unwrap();
    let calm: String = text
        .lines()
        .map(|l| if l.starts_with("d_max = ") { "d_max = 0.0" } else { l })
        .collect::<Vec<_>>()
        .join("\n");
    for (offset, scale) in [([0.0, 0.0], 1e6), ([1e9, 1e9], 1.0)] {
        let moved = sim::generate::transform(&calm, offset, scale).unwrap();
        let sc = Arc::new(Scenario::from_toml(&moved, "<detour>", "detour").unwrap());
        assert_eq!(sc.d_max, 0.0);
        let mut env = Env::new(sc, Mode::Exact).unwrap();
        for e in 0..100 {
            env.reset(1, 0, e).unwrap();
            loop {
                let u = Policy::Goal.act(&mut env);
                if env.step(u).unwrap().1 {
                    break;
                }
            }
            let s = env.finish().unwrap();
            assert!(s.satisfied && s.infeasible_steps == 0, "{offset:?} x {scale}, {e}: {s:?}");
        }
    }
}
