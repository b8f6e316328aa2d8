//! Trained actors: a damaged file is an error and never a panic, and a rollout of an actor is
//! the same for any thread count, with noise too.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sim::actor::{Activation, Actor, ActorInfo, Output, Reference};
use sim::rollout::{RolloutConfig, run};
use sim::{Controller, Scenario};

/// A small actor with deterministic pseudo-random weights.
fn actor(obs_dim: usize) -> Actor {
    with_reference(obs_dim, Reference::default())
}

fn with_reference(obs_dim: usize, reference: Reference) -> Actor {
    let info = ActorInfo {
        scenario: "case1".into(),
        sizes: vec![obs_dim, 24, 24, 2],
        activation: Activation::Tanh,
        output: Output::Tanh,
        action_low: [-1.0, -1.0],
        action_high: [1.0, 1.0],
        library: "test".into(),
        library_version: "0".into(),
        algorithm: "SAC".into(),
    };
    let mut s = 7u64;
    let mut next = move || {
        s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        ((s >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.8
    };
    let weights = info
        .sizes
        .windows(2)
        .map(|w| ((0..w[0] * w[1]).map(|_| next()).collect(), (0..w[1]).map(|_| next()).collect()))
        .collect();
    Actor::new(info, weights, reference).unwrap()
}

#[test]
fn a_damaged_file_is_an_error_never_a_panic() {
    // With reference rows, so that a damaged reference or weight shows in the replay too.
    let obs: Vec<f32> = (0..11 * 4).map(|i| (i as f32 * 0.37).sin()).collect();
    let mut actions = vec![0.0; 8];
    actor(11).act(&obs, &mut actions, &mut sim::actor::Workspace::default());
    let a = with_reference(11, Reference { obs, actions });
    let bytes = a.to_bytes().unwrap();
    assert_eq!(Actor::from_bytes(&bytes).unwrap(), a);
    // Every truncation.
    for n in 0..bytes.len() {
        assert!(Actor::from_bytes(&bytes[..n]).is_err(), "a file cut at {n} bytes was read");
    }
    // Bytes flipped all over the file: an error or an actor, never a panic; a flip in the
    // weights gives an actor with other weights or a non-finite one refused.
    let mut s = 1u64;
    for _ in 0..20_000 {
        s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
        let mut b = bytes.clone();
        let i = (s >> 33) as usize % b.len();
        b[i] ^= 1 << ((s >> 20) % 8);
        let _ = Actor::from_bytes(&b);
    }
}

#[test]
fn an_actor_rollout_is_the_same_for_any_thread_count() {
    // A preset and scenarios of other shapes, motions and task kinds (and observation sizes).
    for name in ["case1", "general", "warehouse", "corridor"] {
        let path = format!("{}/../../scenarios/examples/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        let sc = Arc::new(Scenario::load(if name == "case1" { name } else { &path }).unwrap());
        rollouts_agree(&sc);
    }
}

fn rollouts_agree(sc: &Arc<Scenario>) {
    let actor = Arc::new(actor(sc.obs_dim()));
    for noise in [0.0, 0.25] {
        let mut seen = Vec::new();
        for threads in [1, 2, 3] {
            let cfg = RolloutConfig {
                first_episode: 0,
                episodes: 70,
                policy: Controller::Actor(Arc::clone(&actor)),
                policy_noise: noise,
                mode: shield::Mode::Exact,
                threads,
                seed: 5,
                record_episodes: 0,
            };
            let r = run(Arc::clone(sc), &cfg, &|_| {}, &mut |_, _| Ok(()), &AtomicBool::new(false))
                .unwrap();
            assert_eq!(r.summary.violations, 0, "{}", sc.name);
            assert_eq!(r.summary.policy_noise, noise);
            seen.push(r.episodes);
        }
        assert_eq!(seen[0], seen[1]);
        assert_eq!(seen[0], seen[2]);
    }
}

#[test]
fn an_actor_that_does_not_fit_the_scenario_is_refused() {
    let sc = Arc::new(Scenario::load("case2").unwrap());
    let cfg = RolloutConfig {
        first_episode: 0,
        episodes: 1,
        policy: Controller::Actor(Arc::new(actor(11))),
        policy_noise: 0.0,
        mode: shield::Mode::Exact,
        threads: 1,
        seed: 0,
        record_episodes: 0,
    };
    let e = run(Arc::clone(&sc), &cfg, &|_| {}, &mut |_, _| Ok(()), &AtomicBool::new(false))
        .unwrap_err();
    assert!(e.to_string().contains("11 inputs"), "{e}");
    let bad = RolloutConfig {
        first_episode: 0,
        policy_noise: f64::NAN,
        policy: Controller::Builtin(sim::Policy::Zero),
        ..cfg
    };
    let e = run(sc, &bad, &|_| {}, &mut |_, _| Ok(()), &AtomicBool::new(false)).unwrap_err();
    assert!(e.to_string().contains("policy noise"), "{e}");
}
