//! Scenario files: presets, motion models, and malformed files refused with file, line and
//! reason.

use std::path::Path;

use shield::Vec2;
use sim::Scenario;
use sim::scenario::Motion;

fn fixture(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/scenarios").join(name)
}

#[test]
fn presets_have_the_design_numbers() {
    let c1 = Scenario::preset("case1").unwrap();
    assert_eq!((c1.horizon, c1.u_max, c1.d_max), (300, 0.2, 0.04));
    assert_eq!(c1.target_names(), vec!["charger1", "charger2"]);
    assert_eq!(c1.targets[0].motion.position(0), Vec2::new(1.0, 1.5));
    // Shuttles: out and back at 0.03 m/step.
    assert!((c1.targets[0].motion.position(100) - Vec2::new(4.0, 1.5)).norm() < 1e-12);
    let back = c1.targets[0].motion.position(300); // 9 m out and back 1 m
    assert!((back - Vec2::new(9.0 - 1.0, 1.5)).norm() < 1e-9, "{back:?}");
    assert_eq!(c1.targets[1].motion.position(0), Vec2::new(8.5, 9.0));
    let c2 = Scenario::preset("case2").unwrap();
    assert_eq!(c2.target_names(), vec!["target1", "target2", "charger"]);
    assert_eq!(c2.targets[2].motion.position(0), Vec2::new(8.0, 5.0));
    let Motion::Circle { radius, speed, .. } = c2.targets[2].motion else { panic!("circle") };
    assert_eq!((radius, speed), (3.0, 0.015));
    // The preset files shipped under scenarios/ are the built-in presets.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    for name in ["case1", "case2"] {
        let from_file = Scenario::from_file(&root.join(format!("{name}.toml"))).unwrap();
        assert_eq!(from_file.spec_text, Scenario::preset(name).unwrap().spec_text);
    }
    assert!(Scenario::preset("case3").is_none());
}

#[test]
fn the_reward_is_one_inside_the_goal_and_a_distance_penalty_outside() {
    let r = Scenario::preset("case1").unwrap().reward;
    assert_eq!(r.at(Vec2::new(2.0, 8.5)), 1.0);
    assert!((r.at(Vec2::new(5.0, 8.0)) + 0.02).abs() < 1e-12);
}

/// Each malformed file: its error names the file and the line, and says what is wrong.
#[test]
fn malformed_files_are_refused_with_file_line_and_reason() {
    let cases = [
        (
            "unknown_key.toml",
            16,
            "unknown field `speed`, expected one of `u_max`, `d_max`, `start`",
        ),
        ("wrong_type.toml", 7, "invalid type: string \"long\", expected u32"),
        ("missing_spec.toml", 1, "missing field `spec`"),
        ("unknown_region.toml", 8, "unknown region 'chargr2' (did you mean 'charger2'?)"),
        ("bad_formula.toml", 8, "expected ']' after interval bound"),
        ("fast_target.toml", 38, "faster than the agent can follow"),
        ("empty_world.toml", 10, "empty world"),
        ("not_toml.toml", 1, "expected nothing"),
    ];
    for (file, line, reason) in cases {
        let err = Scenario::from_file(&fixture(file)).unwrap_err();
        let text = err.to_string();
        assert!(text.contains(file), "{file}: {text}");
        assert_eq!(err.line, line, "{file}: {text}");
        assert!(text.contains(reason), "{file}: missing {reason:?} in {text}");
    }
}

/// `[shield]` sets the shield's parameters; a bad value is refused at its own line.
#[test]
fn the_shield_table_sets_parameters_and_refuses_bad_ones() {
    let preset = Scenario::preset("case1").unwrap();
    assert_eq!(preset.shield.qp_margin, 0.05);
    assert_eq!(preset.shield.gamma, shield::Config::new(0.2, 0.04).gamma);
    let text = include_str!("../../../scenarios/case1.toml");
    let with = |table: &str| text.replace("[shield]\n", &format!("[shield]\n{table}\n"));
    let s = Scenario::from_toml(&with("gamma = 0.25\nk_slack = 100.0"), "t.toml", "t").unwrap();
    assert_eq!((s.shield.gamma, s.shield.k_slack, s.shield.qp_margin), (0.25, 100.0, 0.05));
    let line_of = |t: &str, key: &str| t.lines().position(|l| l.starts_with(key)).unwrap() + 1;
    let cases = [
        ("gamma = -1.0", "invalid gamma: -1 must be positive"),
        ("margin = -0.5", "invalid margin: -0.5 must be positive"),
        ("margin = 0.0", "invalid margin: 0 must be positive"),
        ("margin = 1e-15", "margin = 1.000e-15 m is below the rounding floor"),
        ("gama = 0.3", "unknown field `gama`, expected one of `gamma`, `k_slack`"),
        ("k_slack = \"big\"", "invalid type: string \"big\", expected f64"),
    ];
    for (table, reason) in cases {
        let t = with(table);
        let err = Scenario::from_toml(&t, "t.toml", "t").unwrap_err();
        assert_eq!(err.line, line_of(&t, table.split(' ').next().unwrap()), "{table}: {err}");
        assert!(err.to_string().contains(reason), "{table}: missing {reason:?} in {err}");
    }
    // The preset's own qp_margin line, raised past a region's radius.
    let t = text.replace("qp_margin = 0.05", "qp_margin = 0.5");
    let err = Scenario::from_toml(&t, "t.toml", "t").unwrap_err();
    assert_eq!(err.line, line_of(&t, "qp_margin"), "{err}");
    assert!(err.to_string().contains("leaves nothing of region 'charger1'"), "{err}");
}

/// Mistakes that serde alone would let through, or that would only fail (or abort) later:
/// each is refused at its own line with the reason.
#[test]
fn scenarios_that_cannot_work_are_refused_at_their_line() {
    let text = include_str!("../../../scenarios/case1.toml");
    let cases = [
        // A third coordinate, in a plain table and in a tagged one.
        (
            "max = [10.0, 10.0]",
            "max = [10.0, 10.0, 1.0]",
            "invalid length 3, expected two coordinates",
        ),
        (
            "goal = { centre = [2.0, 8.0]",
            "goal = { centre = [2.0, 8.0, 9.0]",
            "invalid length 3, expected two coordinates",
        ),
        ("from = [1.0, 1.5]", "from = [1.0]", "invalid length 1, expected two coordinates"),
        // A key `[disturbance]` does not have.
        (
            "type = \"uniform_disc\"",
            "type = \"uniform_disc\"\nd_max = 0.5",
            "unknown field `d_max`, expected `type`",
        ),
        ("horizon = 300", "horizon = 0", "horizon = 0 steps must be in [1, 1000000]"),
        ("horizon = 300", "horizon = 4294967295", "must be in [1, 1000000]"),
        (
            "start = { type = \"sample\"",
            "start = { type = \"fixed\", position = [50.0, 5.0] }\n#",
            "start: position (50, 5) is not inside the world",
        ),
        (
            "to = [9.0, 1.5]",
            "to = [19.0, 1.5]",
            "target 'charger1' would be at (19, 1.5), outside the world",
        ),
        ("inside = 1.0", "inside = nan", "reward.inside = NaN must be a finite number"),
    ];
    for (from, to, reason) in cases {
        assert!(text.contains(from), "{from}");
        let t = text.replacen(from, to, 1);
        let err = Scenario::from_toml(&t, "t.toml", "t").unwrap_err();
        // The line the error is at: the key that is wrong (the last one `to` adds, but for
        // the commented-out rest of a replaced line).
        let key = to.lines().rfind(|l| !l.starts_with('#')).unwrap();
        let line = t.lines().position(|l| l.contains(key)).unwrap() + 1;
        assert_eq!(err.line, line, "{to}: {err}");
        assert!(err.to_string().contains(reason), "{to}: missing {reason:?} in {err}");
    }
    // A fixed start too far from the one region to reach it by its deadline.
    let t =
        text.replacen("G[0,210] F[0,90] (charger1 | charger2)", "F[0,10] charger1", 1).replacen(
            "start = { type = \"sample\"",
            "start = { type = \"fixed\", position = [9.0, 9.0] }\n#",
            1,
        );
    let err = Scenario::from_toml(&t, "t.toml", "t").unwrap_err();
    assert_eq!(err.line, t.lines().position(|l| l.starts_with("start")).unwrap() + 1, "{err}");
    assert!(err.message.contains("the task cannot be enforced"), "{err}");
    // A fixed start from which the task can be enforced is accepted.
    let t = text.replacen(
        "start = { type = \"sample\"",
        "start = { type = \"fixed\", position = [1.5, 1.5] }\n#",
        1,
    );
    assert!(Scenario::from_toml(&t, "t.toml", "t").is_ok());
}

/// A name that is neither a preset nor a file says so, without a made-up line.
#[test]
fn an_unknown_scenario_name_lists_the_presets() {
    let err = Scenario::load("case9").unwrap_err();
    assert_eq!((err.line, err.column), (0, 0));
    assert_eq!(err.to_string(), "case9: no such file, and not a built-in preset (case1, case2)");
}

/// Spec errors point into the file for every string form whose text maps onto it.
#[test]
fn spec_errors_point_at_the_formula_in_every_string_form() {
    let text = include_str!("../../../scenarios/case1.toml");
    let spec = "spec = \"G[0,210] F[0,90] (charger1 | charger2)\"";
    assert!(text.contains(spec));
    let line = text.lines().position(|l| l.starts_with("spec")).unwrap() + 1;
    for (form, line, column) in [
        ("spec = \"G[0,210] F[0,90] (charger1 | chargr2)\"", line, 38),
        ("spec = 'G[0,210] F[0,90] (charger1 | chargr2)'", line, 38),
        ("spec = \"\"\"\nG[0,210] F[0,90] (charger1 | chargr2)\"\"\"", line + 1, 30),
        // An escape: the error points at the value.
        ("spec = \"\\u0047[0,210] F[0,90] (charger1 | chargr2)\"", line, 8),
    ] {
        let t = text.replacen(spec, form, 1);
        let err = Scenario::from_toml(&t, "t.toml", "t").unwrap_err();
        assert_eq!((err.line, err.column), (line, column), "{form}: {err}");
        assert!(err.message.contains("unknown region 'chargr2'"), "{form}: {err}");
    }
}

#[test]
fn targets_follow_their_motion_models_within_and_past_the_horizon() {
    use std::sync::Arc;
    for name in ["case1", "case2"] {
        let sc = Arc::new(Scenario::preset(name).unwrap());
        let mut env = sim::Env::new(Arc::clone(&sc), shield::Mode::Exact).unwrap();
        env.reset(5, 1, 2).unwrap();
        let mut before: Vec<Vec2> = env.targets().iter().map(|s| s.position).collect();
        // Past the horizon the environment keeps stepping; the precomputed tracks end there.
        for t in 1..=sc.horizon + 5 {
            env.step(Vec2::new(0.05, -0.02)).unwrap();
            for (k, (target, state)) in sc.targets.iter().zip(env.targets()).enumerate() {
                let p = state.position;
                match target.motion {
                    // A random walk moves at most its speed and stays in the world.
                    Motion::RandomWalk { speed, .. } => {
                        assert!((p - before[k]).norm() <= speed + 1e-12);
                        assert!(p.x >= sc.world_min.x && p.x <= sc.world_max.x);
                        assert!(p.y >= sc.world_min.y && p.y <= sc.world_max.y);
                    }
                    // Deterministic models: the model's position, bit for bit.
                    m => assert_eq!(p, m.position(t), "{name}: target {k} at t = {t}"),
                }
                assert_eq!(state.velocity, p - before[k], "{name}: target {k} at t = {t}");
                before[k] = p;
            }
        }
    }
}

/// The annotated example of the README is a scenario that loads, and is the preset `case1`.
#[test]
fn the_readme_example_is_a_valid_scenario() {
    let readme = include_str!("../../../README.md");
    let start = readme.find("```toml\n").expect("a TOML block in the README") + "```toml\n".len();
    let text = &readme[start..start + readme[start..].find("```").unwrap()];
    let s = Scenario::from_toml(text, "README.md", "readme").unwrap();
    let preset = Scenario::preset("case1").unwrap();
    assert_eq!(s.name, "case1");
    assert_eq!(
        (s.horizon, &s.spec_text, s.start.clone()),
        (preset.horizon, &preset.spec_text, preset.start)
    );
    assert_eq!(s.targets, preset.targets);
    assert_eq!(s.shield, preset.shield);
}

/// case 1 with one visit due at t = 3 and a fixed start 7.5 m from it.
fn hopeless(guarantee: &str) -> String {
    include_str!("../../../scenarios/case1.toml")
        .replacen("G[0,210] F[0,90] (charger1 | charger2)", "F[0,3] charger2", 1)
        .replacen(
            "start = { type = \"sample\", around = \"charger1\", radius = 3.0, max_draws = 1000 }",
            "start = { type = \"fixed\", position = [1.0, 9.0] }",
            1,
        )
        .replacen("[shield]", &format!("[shield]\nguarantee = \"{guarantee}\""), 1)
}

/// Other shield parameters are held to the loader's check of a fixed start: a start best effort
/// runs is refused when a proof is asked for, as the loader refuses it.
#[test]
fn with_shield_checks_a_fixed_start_as_the_loader_does() {
    assert!(Scenario::from_toml(&hopeless("proven"), "h.toml", "h").is_err());
    let sc = Scenario::from_toml(&hopeless("best-effort"), "h.toml", "h").expect("best effort");
    assert!(matches!(sc.start, sim::scenario::Start::Fixed(_)));
    let proven = shield::Config { guarantee: shield::Guarantee::Proven, ..sc.shield };
    let e = sc.with_shield(proven).unwrap_err();
    assert!(matches!(e, shield::Error::StartRefused { .. }), "{e}");
    let text = e.to_string();
    assert!(text.contains("barrier there is") && text.contains("h.toml:"), "{text}");
    assert!(sc.with_shield(sc.shield).is_ok());
}

/// From a start it cannot prove, best effort closes in as fast as it can: in the world that
/// fights back the gap to the region shrinks by `u_max - d_max - v_max` every step until the
/// visit (the proof's witness, late), and the episode says its start was not proven; case 1's
/// starts are.
#[test]
fn best_effort_from_an_unproven_start_closes_in_at_full_speed() {
    use std::sync::Arc;
    let sc = Scenario::from_toml(&hopeless("best-effort"), "h.toml", "h").unwrap();
    let gain = sc.u_max - sc.d_max - sc.targets[1].region.v_max;
    let mut env = sim::Env::new(Arc::new(sc.adversarial()), shield::Mode::Exact).unwrap();
    env.reset(0, 0, 0).unwrap();
    assert!(env.barrier() < -30.0, "{}", env.barrier());
    let gap = |env: &sim::Env| (env.agent() - env.targets()[1].position).norm() - 0.5;
    let mut last = gap(&env);
    let mut visited = false;
    while !visited {
        let u = sim::Policy::Adversarial.act(&mut env);
        assert!(!env.step(u).unwrap().1, "the visit is made before the horizon");
        let g = gap(&env);
        visited = env.barrier().is_infinite();
        if !visited {
            assert!(g <= last - gain + 1e-9, "the gap went from {last} to {g} at t = {}", env.t());
        }
        last = g;
    }
    let stats = loop {
        let u = sim::Policy::Adversarial.act(&mut env);
        if env.step(u).unwrap().1 {
            break env.finish().unwrap();
        }
    };
    assert!(!stats.proven_start && !stats.satisfied);
    assert!(stats.max_lateness > 30, "{}", stats.max_lateness);
    let case1 = Arc::new(Scenario::preset("case1").unwrap());
    let mut env = sim::Env::new(case1, shield::Mode::Exact).unwrap();
    env.reset(0, 0, 0).unwrap();
    assert!(env.barrier() >= 0.0);
    while !env.step(Vec2::zeros()).unwrap().1 {}
    assert!(env.finish().unwrap().proven_start);
}

/// Motion envelopes: read from the file, refused at their own line when they are not convex
/// sets inside the world or the motion could leave them, and kept by the motions that react.
#[test]
fn envelopes_are_read_checked_and_kept() {
    let text = include_str!("../../../scenarios/case1.toml");
    let road = "envelope = { type = \"segment\", from = [1.0, 1.5], to = [9.0, 1.5] }";
    let with = |envelope: &str| {
        text.replacen(
            "motion = { type = \"shuttle\", from = [1.0, 1.5], to = [9.0, 1.5], speed = 0.03 }",
            &format!(
                "motion = {{ type = \"shuttle\", from = [1.0, 1.5], to = [9.0, 1.5], speed = 0.03 }}\n{envelope}"
            ),
            1,
        )
    };
    let sc = Scenario::from_toml(&with(road), "e.toml", "e").unwrap();
    assert_eq!(
        sc.targets[0].region.envelope,
        Some(shield::Envelope::Segment { from: Vec2::new(1.0, 1.5), to: Vec2::new(9.0, 1.5) })
    );
    let cases = [
        (
            "envelope = { type = \"segment\", from = [1.0, 1.5], to = [8.0, 1.5] }",
            "reaches (9, 1.5)",
        ),
        ("envelope = { type = \"box\", min = [0.5, 1.0], max = [11.0, 2.0] }", "outside the world"),
        ("envelope = { type = \"box\", min = [2.0, 1.0], max = [1.0, 2.0] }", "below and left"),
        (
            "envelope = { type = \"polygon\", points = [[0.0, 0.0], [10.0, 0.0], [5.0, 1.0], [0.0, 3.0]] }",
            "convex",
        ),
        ("envelope = { type = \"polygon\", points = [[0.0, 0.0], [1.0, 0.0]] }", "at least 3"),
        ("envelope = { type = \"disc\", radius = 1.0 }", "unknown variant `disc`"),
    ];
    for (envelope, reason) in cases {
        let t = with(envelope);
        let err = Scenario::from_toml(&t, "e.toml", "e").unwrap_err();
        let line = t.lines().position(|l| l.starts_with("envelope")).unwrap() + 1;
        assert_eq!(err.line, line, "{envelope}: {err}");
        assert!(err.to_string().contains(reason), "{envelope}: missing {reason:?} in {err}");
    }
    // A circle must fit, and a reactive motion start inside.
    let zone = "envelope = { type = \"box\", min = [1.0, 1.0], max = [4.0, 4.0] }";
    let circle = text.replacen(
        "motion = { type = \"shuttle\", from = [1.0, 1.5], to = [9.0, 1.5], speed = 0.03 }",
        &format!("motion = {{ type = \"circle\", centre = [2.5, 2.5], radius = 1.6, speed = 0.03 }}\n{zone}"),
        1,
    );
    let err = Scenario::from_toml(&circle, "e.toml", "e").unwrap_err();
    assert!(err.to_string().contains("circles around (2.5, 2.5) at radius 1.6"), "{err}");
    let flee = text.replacen(
        "motion = { type = \"shuttle\", from = [1.0, 1.5], to = [9.0, 1.5], speed = 0.03 }",
        &format!("motion = {{ type = \"flee\", start = [1.0, 1.5], speed = 0.03 }}\n{zone}"),
        1,
    );
    let sc = std::sync::Arc::new(Scenario::from_toml(&flee, "e.toml", "e").unwrap());
    for world in [std::sync::Arc::clone(&sc), std::sync::Arc::new(sc.adversarial())] {
        let mut env = sim::Env::new(world, shield::Mode::Exact).unwrap();
        env.reset(1, 0, 0).unwrap();
        let e = sc.targets[0].region.envelope.clone().unwrap();
        let mut moved = 0.0f64;
        loop {
            let u = sim::Policy::Adversarial.act(&mut env);
            let done = env.step(u).unwrap().1;
            let p = env.targets()[0].position;
            assert!(e.contains(p, 1e-12), "{p:?} left {e}");
            moved = moved.max((p - Vec2::new(1.0, 1.5)).norm());
            if done {
                break;
            }
        }
        assert!(moved > 0.1, "the charger moved: {moved}");
        assert!(env.finish().unwrap().satisfied);
    }
}

/// An until that a straight dash wins early: stay in a corridor until a pickup 6.5 m away,
/// moving at 0.02 m/step in any way (no envelope), is reached by t = 120. By t = 120 the pickup
/// could leave the corridor, but it cannot before the shield plans to be there (by t = 67 from
/// this start), so the until's deadline is taken as that, and the scenario is proven; the world
/// that fights back does not break it.
#[test]
fn an_until_won_by_a_straight_dash_is_proven() {
    use std::sync::Arc;
    let text = include_str!("../../../scenarios/examples/pickup_corridor.toml")
        .lines()
        .filter(|l| !l.starts_with("envelope"))
        .collect::<Vec<_>>()
        .join("\n")
        .replace("half = [5.5, 1.0]", "half = [5.5, 1.8]");
    let sc = Scenario::from_toml(&text, "dash.toml", "dash").expect("proven");
    assert!(sc.limitations.is_empty());
    assert!(sc.targets[1].region.envelope.is_none());
    // The same corridor at its first width is refused: the pickup could leave it in 28 steps.
    let narrow = text.replace("half = [5.5, 1.8]", "half = [5.5, 1.0]");
    assert!(Scenario::from_toml(&narrow, "narrow.toml", "narrow").is_err());
    for world in [Arc::new(sc.clone()), Arc::new(sc.adversarial())] {
        let mut env = sim::Env::new(world, shield::Mode::Exact).unwrap();
        for (p, policy) in sim::Policy::ALL.into_iter().enumerate() {
            for e in 0..20 {
                env.reset(7, p as u64, e).unwrap();
                loop {
                    let u = policy.act(&mut env);
                    if env.step(u).unwrap().1 {
                        break;
                    }
                }
                let s = env.finish().unwrap();
                assert!(
                    s.satisfied && s.infeasible_steps == 0 && s.proven_start,
                    "{policy}: {s:?}"
                );
            }
        }
    }
}
