//! The exact shield's guarantee on generated scenarios (`docs/exact-shield.md`, "The claim";
//! `docs/DESIGN.md` §4.3): for every scenario the loader accepts with a proven guarantee and
//! every start the shield accepts, no episode is violated (the STL monitor judges the real
//! trajectory) and no step is infeasible, with the random, greedy and adversarial learners,
//! every disturbance model and every motion model, the adversarial `flee` and `pursue` among
//! them, and in the world that fights back (`Scenario::adversarial`: the disturbance and the
//! regions' moves chosen after the shield's action). Three in four scenarios are also moved
//! and rescaled (lengths from 1e-3 to 1e3 times, offsets up to 1e9 m) or lose their
//! disturbance (`d_max = 0`), or both.

use std::collections::BTreeMap;
use std::sync::Arc;

use shield::Mode;
use sim::generate::{self, Kind};
use sim::{Env, Policy, Scenario};

/// Generated scenarios to try; `GUARANTEE_SCENARIOS` sets another count (the full local run
/// of `docs/BENCHMARKS.md` takes 20,000).
fn scenarios() -> u64 {
    std::env::var("GUARANTEE_SCENARIOS").ok().and_then(|s| s.parse().ok()).unwrap_or(2_000)
}
/// Episodes per scenario and policy.
const EPISODES: u64 = 2;
/// Episodes per scenario and policy in the adversarial world.
const ADVERSARIAL: u64 = 1;

/// Scenario `seed`'s text as the test runs it: as generated (one in four), moved and
/// rescaled, without its disturbance, or both, chosen by the seed.
fn variant(seed: u64, toml: &str) -> (String, &'static str) {
    let scales = [1e-3, 1e-2, 0.1, 10.0, 1e2, 1e3];
    let offsets = [[0.0, 0.0], [1e4, -3e3], [-2e7, 5e6], [1e9, 1e9]];
    let (scale, offset) = (scales[(seed / 4 % 6) as usize], offsets[(seed / 24 % 4) as usize]);
    let calm = |t: &str| {
        t.lines()
            .map(|l| if l.starts_with("d_max = ") { "d_max = 0.0" } else { l })
            .collect::<Vec<_>>()
            .join("\n")
    };
    let moved = |t: &str| generate::transform(t, offset, scale).expect("transform");
    let (text, name) = match seed % 4 {
        0 if seed / 4 % 8 == 3 => match stretched(toml) {
            Some(long) => (long, "long periodic windows"),
            None => (toml.to_owned(), "as generated"),
        },
        0 => (toml.to_owned(), "as generated"),
        1 => (moved(toml), "moved and rescaled"),
        2 => (calm(toml), "d_max = 0"),
        _ => (moved(&calm(toml)), "moved, rescaled, d_max = 0"),
    };
    // One in eight of each: the margin barely above the rounding floor the loader refuses
    // below (`shield::margin_floor` of the world).
    if seed / 4 % 8 == 7
        && let Some(near) = at_floor(&text)
    {
        return (
            near,
            ["as generated", "moved and rescaled", "d_max = 0", "moved, rescaled, d_max = 0"]
                .iter()
                .position(|n| *n == name)
                .map_or(name, |k| {
                    [
                        "margin at its floor",
                        "moved, rescaled, margin at its floor",
                        "d_max = 0, margin at its floor",
                        "moved, rescaled, d_max = 0, margin at its floor",
                    ][k]
                }),
        );
    }
    (text, name)
}

/// `text` with every periodic task's window `G[0,b] F[0,d]` made 20 times longer and the
/// horizon with it: plans of dozens of visits, summarised tails and searches over the first
/// events (`docs/exact-shield.md`, "Long plans"). `None` without a periodic task.
fn stretched(text: &str) -> Option<String> {
    let mut out = String::new();
    let mut rest = text;
    let mut found = false;
    while let Some(i) = rest.find("G[0,") {
        let (head, tail) = rest.split_at(i + 4);
        out.push_str(head);
        let digits: String = tail.chars().take_while(char::is_ascii_digit).collect();
        let after = &tail[digits.len()..];
        match digits.parse::<u64>() {
            Ok(b) if after.starts_with("] F[0,") => {
                out.push_str(&(20 * b).to_string());
                found = true;
            }
            _ => out.push_str(&digits),
        }
        rest = after;
    }
    out.push_str(rest);
    if !found {
        return None;
    }
    let spec_line = out.lines().find(|l| l.starts_with("spec = "))?;
    let spec: String = spec_line.trim_start_matches("spec = ").trim_matches('"').to_owned();
    let horizon = stl::parse(&spec).ok()?.horizon() + 10;
    let lines: Vec<String> = out
        .lines()
        .map(|l| {
            if l.starts_with("horizon = ") { format!("horizon = {horizon}") } else { l.to_owned() }
        })
        .collect();
    Some(lines.join("\n"))
}

/// `text` with `[shield] margin` 1 % above the loader's rounding floor for its world.
fn at_floor(text: &str) -> Option<String> {
    let floor = Scenario::from_toml(text, "<floor>", "floor").ok()?.margin_floor();
    let mut doc: toml::Table = text.parse().ok()?;
    let table = doc.entry("shield").or_insert_with(|| toml::Value::Table(toml::Table::new()));
    table.as_table_mut()?.insert("margin".into(), toml::Value::Float(1.01 * floor));
    toml::to_string(&doc).ok()
}

#[test]
fn no_accepted_start_of_a_generated_scenario_is_ever_violated() {
    let mut accepted_by_kind: BTreeMap<Kind, usize> = BTreeMap::new();
    let mut generated_by_kind: BTreeMap<Kind, usize> = BTreeMap::new();
    let (mut accepted, mut no_start, mut refused, mut episodes) = (0, 0, 0, 0);
    let mut avoid_and_visit = 0;
    let mut accepted_by_feature: BTreeMap<&str, usize> = BTreeMap::new();
    let mut generated_by_feature: BTreeMap<&str, usize> = BTreeMap::new();
    let mut refusals: BTreeMap<String, usize> = BTreeMap::new();
    let mut variants: BTreeMap<&str, usize> = BTreeMap::new();
    let mut accepted_variants: BTreeMap<&str, usize> = BTreeMap::new();
    let mut adversarial_episodes = 0;
    let count = scenarios();
    for seed in 0..count {
        let g = generate::scenario(seed);
        let (toml, variant) = variant(seed, &g.toml);
        *variants.entry(variant).or_default() += 1;
        for k in &g.kinds {
            *generated_by_kind.entry(*k).or_default() += 1;
        }
        for f in &g.features {
            *generated_by_feature.entry(f).or_default() += 1;
        }
        let sc = match Scenario::from_toml(&toml, &format!("<generated {seed}>"), "generated") {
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
        let mut started = false;
        let worlds = [(Arc::clone(&sc), EPISODES), (Arc::new(sc.adversarial()), ADVERSARIAL)];
        for (world, (sc, count)) in worlds.into_iter().enumerate() {
            let mut env = Env::new(sc, Mode::Exact).expect("env");
            for (p, policy) in
                [Policy::Random, Policy::Goal, Policy::Adversarial].into_iter().enumerate()
            {
                for e in 0..count {
                    let k = p as u64 * count + e;
                    match env.reset(seed, world as u64, k) {
                        Ok(()) => {}
                        Err(sim::EnvError::Shield(shield::Error::InfeasibleStart { .. })) => {
                            continue;
                        }
                        Err(other) => panic!("seed {seed}: reset: {other}\n{toml}"),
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
                    adversarial_episodes += world;
                    assert!(
                        stats.satisfied && stats.infeasible_steps == 0,
                        "seed {seed} ({variant}, {} world), {policy} episode {k}: satisfied \
                         {}, robustness {}, {} infeasible steps\n{toml}",
                        ["the scenario's", "the adversarial"][world],
                        stats.satisfied,
                        stats.robustness,
                        stats.infeasible_steps,
                    );
                }
            }
        }
        if started {
            accepted += 1;
            *accepted_variants.entry(variant).or_default() += 1;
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
        "{count} scenarios: {accepted} accepted ({episodes} episodes, {adversarial_episodes} \
         of them in the adversarial world, all satisfied, no infeasible step), {refused} \
         refused at load, {no_start} without a feasible start"
    );
    for (v, n) in &variants {
        let a = accepted_variants.get(v).copied().unwrap_or(0);
        eprintln!("  {v}: {a} of {n} accepted");
    }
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
    assert!(accepted * 10 >= count as usize * 3, "only {accepted} of {count} accepted");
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
