//! The exact shield's guarantee on generated scenarios (`docs/exact-shield.md`, "The claim";
//! `docs/DESIGN.md` §4.3): for every scenario the loader accepts with a proven guarantee and
//! every start the shield accepts, no episode is violated (the STL monitor judges the real
//! trajectory) and no step is infeasible, with the random, greedy and adversarial learners,
//! every disturbance model and every motion model, the adversarial `flee` and `pursue` among
//! them.

use std::collections::BTreeMap;
use std::sync::Arc;

use shield::Mode;
use sim::generate::{self, Kind};
use sim::{Env, Policy, Scenario};

/// Generated scenarios to try.
const SCENARIOS: u64 = 2_000;
/// Episodes per scenario and policy.
const EPISODES: u64 = 2;

#[test]
fn no_accepted_start_of_a_generated_scenario_is_ever_violated() {
    let mut accepted_by_kind: BTreeMap<Kind, usize> = BTreeMap::new();
    let mut generated_by_kind: BTreeMap<Kind, usize> = BTreeMap::new();
    let (mut accepted, mut no_start, mut refused, mut episodes) = (0, 0, 0, 0);
    let mut avoid_and_visit = 0;
    let mut accepted_by_feature: BTreeMap<&str, usize> = BTreeMap::new();
    let mut generated_by_feature: BTreeMap<&str, usize> = BTreeMap::new();
    let mut refusals: BTreeMap<String, usize> = BTreeMap::new();
    for seed in 0..SCENARIOS {
        let g = generate::scenario(seed);
        for k in &g.kinds {
            *generated_by_kind.entry(*k).or_default() += 1;
        }
        for f in &g.features {
            *generated_by_feature.entry(f).or_default() += 1;
        }
        let sc = match Scenario::from_toml(&g.toml, &format!("<generated {seed}>"), "generated") {
            Ok(sc) => Arc::new(sc),
            Err(e) => {
                refused += 1;
                // The reason without its names and numbers.
                let key: String = e
                    .message
                    .split(';')
                    .next()
                    .unwrap_or("")
                    .split('\'')
                    .step_by(2)
                    .collect::<Vec<_>>()
                    .join("_")
                    .chars()
                    .filter(|c| !c.is_ascii_digit())
                    .take(90)
                    .collect();
                *refusals.entry(key).or_default() += 1;
                continue;
            }
        };
        assert!(sc.limitations.is_empty(), "seed {seed}: a proven scenario with limitations");
        let mut env = Env::new(Arc::clone(&sc), Mode::Exact).expect("env");
        let mut started = false;
        for (p, policy) in
            [Policy::Random, Policy::Goal, Policy::Adversarial].into_iter().enumerate()
        {
            for e in 0..EPISODES {
                let k = p as u64 * EPISODES + e;
                match env.reset(seed, 0, k) {
                    Ok(()) => {}
                    Err(sim::EnvError::Shield(shield::Error::InfeasibleStart { .. })) => continue,
                    Err(other) => panic!("seed {seed}: reset: {other}\n{}", g.toml),
                }
                started = true;
                loop {
                    let u = policy.act(&mut env);
                    let (_, done) = env.step(u).expect("step");
                    if done {
                        break;
                    }
                }
                let stats = env.finish().expect("finish");
                episodes += 1;
                assert!(
                    stats.satisfied && stats.infeasible_steps == 0,
                    "seed {seed}, {policy} episode {k}: satisfied {}, robustness {}, {} \
                     infeasible steps\n{}",
                    stats.satisfied,
                    stats.robustness,
                    stats.infeasible_steps,
                    g.toml
                );
            }
        }
        if started {
            accepted += 1;
            let visits = g.kinds.iter().any(|k| !matches!(k, Kind::KeepOut));
            if visits && g.kinds.contains(&Kind::KeepOut) {
                avoid_and_visit += 1;
            }
            for k in &g.kinds {
                *accepted_by_kind.entry(*k).or_default() += 1;
            }
            for f in &g.features {
                *accepted_by_feature.entry(f).or_default() += 1;
            }
        } else {
            no_start += 1;
        }
    }
    eprintln!(
        "{SCENARIOS} scenarios: {accepted} accepted ({episodes} episodes, all satisfied, no \
         infeasible step), {refused} refused at load, {no_start} without a feasible start"
    );
    eprintln!("  avoid regions together with visits: {avoid_and_visit} accepted");
    for k in Kind::ALL {
        eprintln!(
            "  {k:?}: {} of {} accepted",
            accepted_by_kind.get(&k).copied().unwrap_or(0),
            generated_by_kind.get(&k).copied().unwrap_or(0)
        );
    }
    for f in generate::FEATURES {
        eprintln!(
            "  {f}: {} of {} accepted",
            accepted_by_feature.get(f).copied().unwrap_or(0),
            generated_by_feature.get(f).copied().unwrap_or(0)
        );
    }
    for (why, n) in &refusals {
        eprintln!("  refused {n}: {why}...");
    }
    assert!(accepted * 10 >= SCENARIOS as usize * 3, "only {accepted} of {SCENARIOS} accepted");
    assert!(avoid_and_visit >= 50, "only {avoid_and_visit} accepted with avoid regions and visits");
    for k in Kind::ALL {
        assert!(
            accepted_by_kind.get(&k).copied().unwrap_or(0) > 0,
            "no accepted scenario with {k:?}"
        );
    }
    for f in generate::FEATURES {
        assert!(
            accepted_by_feature.get(f).copied().unwrap_or(0) > 0,
            "no accepted scenario with {f}"
        );
    }
}
