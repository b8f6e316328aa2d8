//! Every task kind the exact shield accepts, with disc and box regions, in closed loop: the
//! random, greedy and adversarial learners, the worst-magnitude disturbance, regions that move
//! (the adversarial `flee` and `pursue` among them). Every episode must be judged satisfied by
//! the STL monitor with no infeasible step, and the shield must have had work to do.

use std::sync::Arc;

use shield::Mode;
use sim::{Env, Policy, Scenario};

fn shape(boxed: bool, r: f64) -> String {
    if boxed {
        format!("{{ type = \"box\", half = [{r}, {}] }}", r * 0.8)
    } else {
        format!("{{ type = \"disc\", radius = {r} }}")
    }
}

/// A scenario in a 10 x 10 world with an agent of `u_max 0.25`, `d_max 0.05`.
fn scenario(spec: &str, start: &str, targets: &[(&str, String, f64, String)]) -> Scenario {
    let mut text = format!(
        "horizon = 300\nspec = \"{spec}\"\n[world]\nmin = [0.0, 0.0]\nmax = [10.0, 10.0]\n\
         [agent]\nu_max = 0.25\nd_max = 0.05\nstart = {start}\n[disturbance]\ntype = \"boundary\"\n\
         [reward]\ngoal = {{ centre = [1.0, 9.0], radius = 0.5 }}\n"
    );
    for (name, shape, v_max, motion) in targets {
        text += &format!(
            "[[targets]]\nname = \"{name}\"\nshape = {shape}\nv_max = {v_max}\nmotion = {motion}\n"
        );
    }
    Scenario::from_toml(&text, "<task kinds>", "kinds").unwrap_or_else(|e| panic!("{e}\n{text}"))
}

fn check(what: &str, sc: Scenario) {
    let sc = Arc::new(sc);
    assert!(sc.limitations.is_empty(), "{what}: {:?}", sc.limitations);
    let mut env = Env::new(Arc::clone(&sc), Mode::Exact).unwrap();
    let (mut episodes, mut interventions) = (0, 0);
    for (p, policy) in [Policy::Random, Policy::Goal, Policy::Adversarial].into_iter().enumerate() {
        for k in 0..20 {
            env.reset(7, p as u64, k).unwrap_or_else(|e| panic!("{what}: {e}"));
            loop {
                let u = policy.act(&mut env);
                if env.step(u).unwrap().1 {
                    break;
                }
            }
            let s = env.finish().unwrap();
            assert!(
                s.satisfied && s.infeasible_steps == 0,
                "{what}, {policy} episode {k}: satisfied {} (robustness {}), {} infeasible steps",
                s.satisfied,
                s.robustness,
                s.infeasible_steps
            );
            episodes += 1;
            interventions += s.interventions;
        }
    }
    assert_eq!(episodes, 60);
    assert!(interventions > 0, "{what}: the shield never had to act");
}

const NEAR: &str = "{ type = \"sample\", around = \"home\", radius = 0.3 }";

fn home() -> (&'static str, String, f64, String) {
    ("home", shape(false, 0.5), 0.0, "{ type = \"static\", position = [2.0, 2.0] }".into())
}

#[test]
fn reach_and_reach_hold() {
    for boxed in [false, true] {
        for spec in ["F[20,80] r", "F[20,80] G[0,10] r"] {
            let r = (
                "r",
                shape(boxed, 0.6),
                0.02,
                "{ type = \"flee\", start = [6.0, 6.0], speed = 0.02 }".into(),
            );
            check(
                &format!("{spec} ({})", if boxed { "box" } else { "disc" }),
                scenario(&format!("{spec} & G[0,0] home"), NEAR, &[r, home()]),
            );
        }
    }
}

#[test]
fn periodic_and_disjunction() {
    for boxed in [false, true] {
        let r = (
            "r",
            shape(boxed, 0.5),
            0.03,
            "{ type = \"shuttle\", from = [7.0, 2.0], to = [7.0, 8.0], speed = 0.03 }".into(),
        );
        let s = (
            "s",
            shape(!boxed, 0.5),
            0.01,
            "{ type = \"random_walk\", start = [2.0, 8.0], speed = 0.01, turn = 0.4 }".into(),
        );
        let kind = if boxed { "box" } else { "disc" };
        check(
            &format!("periodic ({kind})"),
            scenario("G[0,200] F[0,90] r & G[0,0] home", NEAR, &[r.clone(), home()]),
        );
        check(
            &format!("disjunction ({kind})"),
            scenario("G[0,200] F[0,70] (r | s) & G[0,0] home", NEAR, &[r, s, home()]),
        );
    }
}

#[test]
fn keep_inside_and_out() {
    for boxed in [false, true] {
        let kind = if boxed { "box" } else { "disc" };
        let area = (
            "area",
            shape(boxed, 1.5),
            0.01,
            "{ type = \"flee\", start = [6.0, 5.0], speed = 0.01 }".into(),
        );
        check(
            &format!("keep inside ({kind})"),
            scenario("G[60,120] area & G[0,0] home", NEAR, &[area, home()]),
        );
        let rock = (
            "rock",
            shape(boxed, 0.5),
            0.01,
            "{ type = \"pursue\", start = [5.0, 5.0], speed = 0.01 }".into(),
        );
        check(
            &format!("keep out ({kind})"),
            scenario("G[0,299] !rock", "{ type = \"sample\" }", &[rock]),
        );
    }
}

#[test]
fn until_with_a_disc_or_a_box_to_keep() {
    for boxed in [false, true] {
        let kind = if boxed { "box" } else { "disc" };
        let hall =
            ("hall", shape(boxed, 3.5), 0.0, "{ type = \"static\", position = [5.0, 5.0] }".into());
        let desk = (
            "desk",
            shape(!boxed, 0.4),
            0.005,
            "{ type = \"flee\", start = [6.5, 5.5], speed = 0.005 }".into(),
        );
        let dock =
            ("dock", shape(boxed, 0.5), 0.0, "{ type = \"static\", position = [9.0, 9.0] }".into());
        let start = "{ type = \"fixed\", position = [3.0, 5.0] }";
        check(
            &format!("until ({kind})"),
            scenario("hall U[0,100] desk & F[150,250] dock", start, &[hall, desk, dock]),
        );
    }
}

#[test]
fn keep_out_of_regions_in_the_way_of_visits() {
    for boxed in [false, true] {
        let kind = if boxed { "box" } else { "disc" };
        let beacon = (
            "beacon",
            shape(boxed, 0.5),
            0.0,
            "{ type = \"static\", position = [8.5, 5.0] }".into(),
        );
        let rock =
            ("rock", shape(boxed, 0.6), 0.0, "{ type = \"static\", position = [5.5, 5.0] }".into());
        let post = (
            "post",
            shape(!boxed, 0.3),
            0.002,
            "{ type = \"pursue\", start = [3.0, 7.5], speed = 0.002 }".into(),
        );
        let home =
            ("home", shape(false, 0.5), 0.0, "{ type = \"static\", position = [2.0, 4.0] }".into());
        let near = "{ type = \"sample\", around = \"home\", radius = 0.3 }";
        check(
            &format!("keep out in the way ({kind})"),
            scenario(
                "G[0,200] F[0,80] beacon & G[0,299] !rock & G[0,299] !post & G[0,0] home",
                near,
                &[beacon, rock, post, home],
            ),
        );
    }
}
