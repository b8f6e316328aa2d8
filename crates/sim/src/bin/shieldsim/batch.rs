//! `shieldsim batch`: N environments stepped in lockstep with random actions, timed.

use std::io::Write;
use std::sync::Arc;

use super::{BatchArgs, RunArgs, scenario};

pub(crate) fn batch(w: &mut impl Write, args: BatchArgs) -> anyhow::Result<()> {
    use rand::{RngExt, SeedableRng};
    use sim::batch::{Batch, Outputs};

    let BatchArgs { run: RunArgs { scenario: name, shield, threads, seed, json }, envs: n, steps } =
        args;
    let sc = Arc::new(scenario(&name)?);
    let threads = sim::rollout::threads_or_all(threads.map(|t| t as usize));
    let u_max = sc.u_max;
    let mut b = Batch::new(Arc::clone(&sc), n as usize, shield, seed, threads)?;
    // The executed actions in a learner's units too, as `pyshield.VectorEnv` reports them.
    let mut out = Outputs { action_scale: u_max, ..Outputs::for_batch(&b) };
    // A pool of random action batches, drawn before timing (as a learner's actions are given).
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let pool: Vec<Vec<f64>> = (0..16)
        .map(|_| (0..2 * n).map(|_| u_max * (2.0 * rng.random::<f64>() - 1.0)).collect())
        .collect();
    b.reset(Some(seed), &mut out.obs)?;
    // Step 0 is an untimed warm-up (thread pool start, first allocations).
    let (_, warm) = b.time_steps(&pool, 0, 1, &mut out)?;
    let (wall, timed) = b.time_steps(&pool, 1, steps as usize, &mut out)?;
    let (finished, wall) = (warm + timed, wall.as_secs_f64());
    let env_steps = n * steps;
    let rate = if wall > 0.0 { env_steps as f64 / wall } else { 0.0 };
    if json {
        let v = serde_json::json!({
            "scenario": sc.name, "shield": shield.name(), "envs": n, "steps": steps,
            "threads": threads, "env_steps": env_steps, "wall_seconds": wall,
            "env_steps_per_second": rate, "episodes_finished": finished,
        });
        writeln!(w, "{v}")?;
    } else {
        writeln!(
            w,
            "{} envs x {steps} steps of {} ({} shield, {threads} threads): {rate:.3e} env-steps/s",
            n,
            sc.name,
            shield.name()
        )?;
    }
    Ok(())
}
