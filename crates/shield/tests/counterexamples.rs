//! Scenarios a review of the exact shield's proof found outside it (docs/exact-shield.md):
//! each is either refused with the condition it breaks, or, scripted the way that broke the
//! guarantee, judged satisfied by the STL monitor on the real trajectory.

use shield::{Config, Error, Region, Shape, Shield, TargetState, Vec2};
use stl::{Mode as EndMode, Monitor};

fn disc(name: &str, r: f64) -> Region {
    Region { name: name.into(), shape: Shape::Disc { radius: r }, v_max: 0.0, envelope: None }
}

/// Static regions at `centres`, no disturbance, the learner scripted by `learner(t, x)`.
/// Returns the STL verdict on the trajectory, the number of infeasible steps and a log.
fn run(
    spec: &str,
    regions: &[Region],
    centres: &[Vec2],
    config: Config,
    x0: Vec2,
    horizon: i64,
    learner: impl Fn(i64, Vec2) -> Vec2,
) -> (bool, usize, String) {
    let formula = stl::parse(spec).unwrap();
    let mut sh = Shield::new(&formula, regions.to_vec(), config).unwrap();
    let b0 = sh.reset(x0, centres, 0).unwrap();
    assert!(b0 >= 0.0, "{spec}: the start is refused (barrier {b0})");
    let targets: Vec<TargetState> =
        centres.iter().map(|&position| TargetState { position, velocity: Vec2::zeros() }).collect();
    let (mut x, mut trajectory, mut infeasible, mut log) = (x0, vec![x0], 0, String::new());
    for t in 0..horizon {
        let r = sh.filter(x, learner(t, x), &targets, t).unwrap();
        assert!(r.action.norm() <= config.u_max * (1.0 + 1e-9));
        infeasible += usize::from(!r.feasible);
        log += &format!("t={t} x=({:.3},{:.3}) b={:.3}\n", x.x, x.y, r.barrier);
        x += r.action;
        trajectory.push(x);
    }
    let names: Vec<&str> = regions.iter().map(|r| r.name.as_str()).collect();
    let columns: Vec<Vec<f64>> = regions
        .iter()
        .zip(centres)
        .map(|(r, &c)| trajectory.iter().map(|&x| r.shape.membership(c, x)).collect())
        .collect();
    let cols: Vec<&[f64]> = columns.iter().map(Vec::as_slice).collect();
    let monitor = Monitor::new(&formula, &names).unwrap();
    (monitor.satisfied_at(&cols, 0, EndMode::Strict).unwrap(), infeasible, log)
}

/// Toward `goal` at full speed.
fn toward(goal: Vec2, x: Vec2, u_max: f64) -> Vec2 {
    let d = goal - x;
    if d.norm() > u_max { d * (u_max / d.norm()) } else { d }
}

fn refused(spec: &str, regions: &[Region], centres: &[Vec2], config: Config) -> Vec<String> {
    let formula = stl::parse(spec).unwrap();
    let mut sh = Shield::new(&formula, regions.to_vec(), config).unwrap();
    match sh.reset(Vec2::zeros(), centres, 0) {
        Err(Error::Unproven { limitations }) => {
            limitations.into_iter().flat_map(|l| l.regions).collect()
        }
        other => panic!("{spec}: expected a refusal, got {other:?}"),
    }
}

/// An until whose target has an alternative that straddles the region kept: the agent could
/// wait there and be asked to stay outside what it keeps. Refused; with the alternative inside,
/// a learner that enters it and leaves again is kept inside.
#[test]
fn until_alternatives_must_all_lie_inside_the_region_kept() {
    let config = Config::new(1.0, 0.1);
    let spec = "K U[5,20] (P1 | P2)";
    let regions = [disc("K", 5.0), disc("P1", 0.5), disc("P2", 1.0)];
    let straddling = [Vec2::zeros(), Vec2::new(-3.0, 0.0), Vec2::new(5.8, 0.0)];
    let names = refused(spec, &regions, &straddling, config);
    assert!(names.contains(&"P2".to_string()) && !names.contains(&"P1".to_string()), "{names:?}");
    let inside = [Vec2::zeros(), Vec2::new(-3.0, 0.0), Vec2::new(3.5, 0.0)];
    let learner = |t: i64, x: Vec2| match t {
        0 => toward(Vec2::new(3.5, 0.0), x, 1.0),
        _ => toward(Vec2::new(0.0, -4.8), x, 1.0),
    };
    let (ok, infeasible, log) =
        run(spec, &regions, &inside, config, Vec2::new(2.0, 0.0), 25, learner);
    assert!(ok && infeasible == 0, "{infeasible} infeasible steps\n{log}");
}

/// A hold entered in another alternative than the plan's, from which the next deadline could
/// not be met: the shield must not take it (the learner pulls the agent deep into it).
#[test]
fn a_hold_in_another_alternative_is_taken_only_if_the_plan_stays_valid() {
    let config = Config::new(1.0, 0.0);
    let spec = "F[0,3] G[0,5] (A | B) & F[0,12] C";
    let regions = [disc("A", 1.0), disc("B", 1.0), disc("C", 0.5)];
    let centres = [Vec2::zeros(), Vec2::new(-2.2, 0.0), Vec2::new(4.0, 0.0)];
    let learner = |t: i64, x: Vec2| match t {
        0 => Vec2::new(-0.25, 0.0),
        _ => toward(Vec2::new(-3.2, 0.0), x, 1.0),
    };
    let (ok, infeasible, log) =
        run(spec, &regions, &centres, config, Vec2::new(-1.05, 0.0), 25, learner);
    assert!(ok && infeasible == 0, "{infeasible} infeasible steps\n{log}");
}

/// A region to avoid whose window opens later: kept out from the start, so a learner that
/// heads for its centre before the window opens is never caught inside it; a start inside it
/// is refused.
#[test]
fn a_region_to_avoid_is_kept_out_before_its_window_opens() {
    let config = Config::new(1.0, 0.1);
    let spec = "G[5,10] !A";
    let regions = [disc("A", 3.0)];
    let centres = [Vec2::zeros()];
    let formula = stl::parse(spec).unwrap();
    let mut sh = Shield::new(&formula, regions.to_vec(), config).unwrap();
    assert_eq!(sh.reset(Vec2::zeros(), &centres, 0).unwrap(), f64::NEG_INFINITY);
    assert!(sh.start_problem(Vec2::zeros()).is_some_and(|why| why.to_string().contains("'A'")));
    let learner = |_: i64, x: Vec2| toward(Vec2::zeros(), x, 1.0);
    let (ok, infeasible, log) =
        run(spec, &regions, &centres, config, Vec2::new(3.5, 0.0), 12, learner);
    assert!(ok && infeasible == 0, "{infeasible} infeasible steps\n{log}");
}

/// A large disc to avoid: its octagon reaches `(R + g) / cos 22.5° - R` past it, more than the
/// `g / cos 22.5°` of a box, and a target at 22.5° just outside the box figure is too near.
#[test]
fn the_room_around_a_disc_to_avoid_counts_its_octagon_s_corners() {
    let config = Config::new(0.3, 0.05);
    let spec = "G[0,50] !A & F[0,40] T";
    let regions = [disc("A", 10.0), disc("T", 0.5)];
    let a = 22.5f64.to_radians();
    let centres = [Vec2::zeros(), Vec2::new(a.cos(), a.sin()) * 11.264];
    let names = refused(spec, &regions, &centres, config);
    assert!(names.contains(&"A".to_string()) && names.contains(&"T".to_string()), "{names:?}");
    // Twice as far, the room is there.
    let far = [Vec2::zeros(), Vec2::new(a.cos(), a.sin()) * 14.0];
    let formula = stl::parse(spec).unwrap();
    let mut sh = Shield::new(&formula, regions.to_vec(), config).unwrap();
    assert!(sh.reset(Vec2::new(0.0, -12.0), &far, 0).is_ok());
}

/// A region both to avoid and to visit: refused with its name, not left to a barrier of -inf.
#[test]
fn a_region_both_avoided_and_visited_is_refused() {
    let config = Config::new(0.3, 0.05);
    let names = refused("G[0,5] !A & F[10,20] A", &[disc("A", 1.0)], &[Vec2::zeros()], config);
    assert_eq!(names, ["A"]);
}

/// A hold entered in an alternative that straddles the region a pending until keeps: holding
/// there would ask the agent to leave it, so the shield does not take the hold.
#[test]
fn a_hold_outside_what_an_until_keeps_is_not_taken() {
    let config = Config::new(1.0, 0.1);
    let spec = "K U[0,30] P & F[0,20] G[0,5] (A | B)";
    let regions = [disc("K", 5.0), disc("P", 0.5), disc("A", 1.0), disc("B", 1.0)];
    let centres = [Vec2::zeros(), Vec2::new(-3.0, 0.0), Vec2::new(0.0, 3.0), Vec2::new(5.85, 0.0)];
    let learner = |_: i64, x: Vec2| toward(Vec2::new(4.88, 0.0), x, 1.0);
    let (ok, infeasible, log) =
        run(spec, &regions, &centres, config, Vec2::new(2.0, 0.0), 32, learner);
    assert!(ok && infeasible == 0, "{infeasible} infeasible steps\n{log}");
}
