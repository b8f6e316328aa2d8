//! Scenario values at the edges of floating point and of what a specification can name: each
//! refused at load with the file, line and reason, or run without a crash.

use std::sync::Arc;

use shield::Mode;
use sim::{Env, Scenario};

/// Case 1's text with `from` replaced by `to` (each must occur).
fn case1_with(edits: &[(&str, &str)]) -> String {
    let mut text = sim::scenario::PRESETS[0].1.to_owned();
    for (from, to) in edits {
        assert!(text.contains(from), "{from}");
        text = text.replacen(from, to, 1);
    }
    text
}

#[test]
fn target_names_a_spec_cannot_name_are_refused() {
    for bad in ["", "two words", "F", "and", "true", "ünï", "1a", "a-b"] {
        let text = case1_with(&[
            ("name = \"charger2\"", &format!("name = {bad:?}")),
            ("(charger1 | charger2)", "charger1"),
        ]);
        let e = Scenario::from_toml(&text, "names.toml", "names").unwrap_err();
        assert!(e.message.contains("a specification could not name it"), "{bad:?}: {e}");
        assert_eq!(e.origin, "names.toml");
        // The line of the target's name.
        let line = text.lines().position(|l| l == format!("name = {bad:?}"));
        assert_eq!(Some(e.line), line.map(|l| l + 1), "{bad:?}: {e}");
    }
    // Names a spec can use are taken.
    for good in ["_x", "dock_2", "B1"] {
        let text = case1_with(&[
            ("name = \"charger2\"", &format!("name = {good:?}")),
            ("(charger1 | charger2)", "charger1"),
        ]);
        assert!(Scenario::from_toml(&text, "names.toml", "names").is_ok(), "{good}");
    }
}

#[test]
fn a_circle_with_a_nan_phase_is_refused_for_its_phase() {
    let text = case1_with(&[(
        "motion = { type = \"shuttle\", from = [8.5, 9.0], to = [8.5, 1.0], speed = 0.03 }",
        "motion = { type = \"circle\", centre = [5.0, 5.0], radius = 3.0, speed = 0.01, phase = nan }",
    )]);
    let e = Scenario::from_toml(&text, "phase.toml", "phase").unwrap_err();
    assert!(e.message.contains("phase = NaN must be a finite angle"), "{e}");
    assert!(!e.message.contains("radius must"), "{e}");
}

#[test]
fn a_world_wider_than_floating_point_is_refused() {
    let text = case1_with(&[
        ("min = [0.0, 0.0]", "min = [-1.7e308, 0.0]"),
        ("max = [10.0, 10.0]", "max = [1.7e308, 10.0]"),
    ]);
    let e = Scenario::from_toml(&text, "wide.toml", "wide").unwrap_err();
    assert!(e.message.contains("wider than floating point can measure"), "{e}");
    assert_eq!(e.line, 10, "{e}");
}

#[test]
fn no_feasible_start_names_the_file_and_line_of_the_start() {
    // One draw from the whole world, and a deadline no draw can meet.
    let text = case1_with(&[
        (
            "start = { type = \"sample\", around = \"charger1\", radius = 3.0, max_draws = 1000 }",
            "start = { type = \"sample\", max_draws = 1 }",
        ),
        ("G[0,210] F[0,90] (charger1 | charger2)", "F[0,1] charger1"),
    ]);
    let sc = Arc::new(Scenario::from_toml(&text, "late.toml", "late").unwrap());
    let mut env = Env::new(sc, Mode::Exact).unwrap();
    let e = env.reset(0, 0, 0).unwrap_err().to_string();
    let line = text.lines().position(|l| l.starts_with("start = ")).unwrap() + 1;
    assert!(e.contains(&format!("late.toml:{line}:9: agent.start")), "{e}");
}

/// A box that flees, whose corner hold needs 0.19997 of `u_max = 0.2` (`sqrt(2) rho`), entered
/// from a start on its corner, in the world that fights back (the disturbance of exactly
/// `d_max` chosen after the action): rounding once put the barrier under the margin here, the
/// step became infeasible and the fallback headed for the box's centre, missing the deadline.
#[test]
fn a_fleeing_box_held_from_its_corner_is_kept_against_an_adversarial_world() {
    // rho = d_max + v_max + margin = 0.19997 / sqrt(2).
    let v = 0.19997 / std::f64::consts::SQRT_2 - 0.04 - 1.3e-9;
    let text = format!(
        r#"
horizon = 80
spec = "F[0,60] G[0,10] crate"
[world]
min = [0.0, 0.0]
max = [12.0, 12.0]
[agent]
u_max = 0.2
d_max = 0.04
start = {{ type = "fixed", position = [4.99, 4.99] }}
[reward]
goal = {{ centre = [1.0, 1.0], radius = 0.5 }}
[[targets]]
name = "crate"
shape = {{ type = "box", half = [1.0, 0.8] }}
v_max = {v}
motion = {{ type = "flee", start = [6.0, 5.8], speed = {v} }}
"#
    );
    let sc = Scenario::from_toml(&text, "corner.toml", "corner").expect("proven");
    assert!(sc.limitations.is_empty());
    for world in [sc.clone(), sc.adversarial()] {
        let mut env = Env::new(Arc::new(world), Mode::Exact).unwrap();
        for (p, policy) in
            [sim::Policy::Random, sim::Policy::Goal, sim::Policy::Adversarial].iter().enumerate()
        {
            for e in 0..40 {
                env.reset(3, p as u64, e).unwrap();
                loop {
                    let u = policy.act(&mut env);
                    if env.step(u).unwrap().1 {
                        break;
                    }
                }
                let s = env.finish().unwrap();
                assert!(s.satisfied && s.infeasible_steps == 0, "{policy} {e}: {s:?}");
            }
        }
    }
}

/// Other shield parameters for a loaded scenario (`with_shield`, Python's `shield_params`)
/// are held to the same rounding floor as the file's.
#[test]
fn with_shield_refuses_a_margin_below_the_worlds_floor() {
    let sc = Scenario::preset("case1").unwrap();
    assert!(sc.margin_floor() > 0.0 && sc.margin_floor() <= sc.shield.margin);
    let e = sc.with_shield(shield::Config { margin: 1e-15, ..sc.shield }).unwrap_err();
    assert!(e.to_string().contains("below the rounding floor"), "{e}");
    assert!(
        sc.with_shield(shield::Config { margin: 2.0 * sc.margin_floor(), ..sc.shield }).is_ok()
    );
}
