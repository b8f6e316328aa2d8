//! The actors committed for docs/RESULTS.md's transfer study reproduce their learner on every
//! observation recorded with them.

use std::path::PathBuf;

use sim::Scenario;
use sim::actor::Actor;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Every recorded observation (10,000 per
/// actor, met under the run's shield) gives the learner's own action within 1e-5.
#[test]
fn committed_actors_match_their_learner_on_every_recorded_observation() {
    let dir = repo().join("results/actors");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "safetensors"))
        .collect();
    files.sort();
    assert_eq!(files.len(), 5, "{files:?}");
    for f in &files {
        let actor = Actor::load(f).unwrap();
        let rows = actor.reference().rows();
        assert!(rows >= 10_000, "{}: {rows} reference rows", f.display());
        let (diff, row) = actor.reference_error(usize::MAX).unwrap();
        println!("{}: {rows} rows, largest difference {diff:e} (row {row})", f.display());
        assert!(diff <= 1e-5, "{}: {diff} at row {row}", f.display());
        let sizes = &actor.info().sizes;
        let sc = Scenario::load(&actor.info().scenario).unwrap();
        assert_eq!(sizes[..], [sc.obs_dim(), 256, 256, 256, 256, 2], "{}", f.display());
    }
}
