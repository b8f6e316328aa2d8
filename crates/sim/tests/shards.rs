//! A rollout split into shards (`first_episode`) merges back to the rollout in one piece,
//! every key but the timing equal to the bit.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sim::rollout::{RolloutConfig, run};
use sim::{Policy, Scenario, Summary};

fn summary(sc: &Arc<Scenario>, mode: shield::Mode, first: u64, n: u64) -> Summary {
    let cfg = RolloutConfig {
        episodes: n,
        first_episode: first,
        policy: Policy::Random.into(),
        policy_noise: 0.1,
        mode,
        threads: 2,
        seed: 9,
        record_episodes: 0,
    };
    run(Arc::clone(sc), &cfg, &|_| {}, &mut |_, _| Ok(()), &AtomicBool::new(false)).unwrap().summary
}

fn without_timing(mut s: Summary) -> Summary {
    s.wall_seconds = 0.0;
    s.steps_per_second = 0.0;
    s.threads = 0;
    s
}

#[test]
fn shards_merge_to_the_whole_for_every_mode() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/examples");
    let files = ["general", "obstacles", "detour"].map(|n| format!("{dir}/{n}.toml"));
    let names = ["case1", "case2"].into_iter().chain(files.iter().map(String::as_str));
    for preset in names {
        let sc = Arc::new(Scenario::load(preset).unwrap());
        for mode in shield::Mode::ALL {
            let whole = summary(&sc, mode, 0, 150);
            let parts =
                [summary(&sc, mode, 97, 53), summary(&sc, mode, 0, 1), summary(&sc, mode, 1, 96)];
            let merged = Summary::merge(&parts).unwrap();
            assert_eq!(without_timing(merged), without_timing(whole.clone()), "{preset} {mode}");
            // Through JSON, as shards from other processes arrive.
            let json: Vec<Summary> = parts
                .iter()
                .map(|p| serde_json::from_str(&serde_json::to_string(p).unwrap()).unwrap())
                .collect();
            assert_eq!(without_timing(Summary::merge(&json).unwrap()), without_timing(whole));
        }
    }
}

#[test]
fn merge_refuses_gaps_overlaps_and_other_rollouts() {
    let sc = Arc::new(Scenario::load("case1").unwrap());
    let a = summary(&sc, shield::Mode::None, 0, 10);
    let b = summary(&sc, shield::Mode::None, 12, 5);
    assert!(
        Summary::merge(&[a.clone(), b]).unwrap_err().to_string().contains("ends before episode 10")
    );
    let overlap = summary(&sc, shield::Mode::None, 5, 10);
    assert!(Summary::merge(&[a.clone(), overlap]).is_err());
    let other = summary(&sc, shield::Mode::Exact, 10, 5);
    assert!(Summary::merge(&[a, other]).unwrap_err().to_string().contains("'shield'"));
    assert!(Summary::merge(&[]).is_err());
}
