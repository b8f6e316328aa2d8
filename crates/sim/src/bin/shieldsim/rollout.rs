//! `shieldsim rollout`: episodes with the shield in the loop, a progress bar, an optional MCAP
//! log, and the summary.

use std::io::{self, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use sim::mcap_log::{LogError, McapLog};
use sim::rollout::RolloutConfig;
use sim::{Controller, PolicyFileError};

use super::{RolloutArgs, RunArgs, scenario};

pub(crate) fn rollout(out: &mut impl Write, args: RolloutArgs) -> anyhow::Result<()> {
    let RolloutArgs {
        run: RunArgs { scenario: name, shield, threads, seed, json },
        episodes,
        first_episode,
        policy,
        policy_noise,
        any_scenario,
        mcap,
        mcap_episodes,
        world,
    } = args;
    let sc = scenario(&name)?;
    let sc = Arc::new(if world == "adversarial" { sc.adversarial() } else { sc });
    let spec = policy;
    let policy = Controller::open(&spec)?;
    if let Controller::Actor(actor) = &policy {
        actor
            .check_scenario(&sc, !any_scenario)
            .map_err(|error| PolicyFileError { path: PathBuf::from(&spec), error })?;
    }
    let threads = sim::rollout::threads_or_all(threads.map(|t| t as usize));
    let cfg = RolloutConfig {
        episodes,
        first_episode,
        policy,
        policy_noise,
        mode: shield,
        threads,
        seed,
        record_episodes: if mcap.is_some() { mcap_episodes } else { 0 },
    };
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        // A second Ctrl-C while finishing still kills the process.
        let _ = ctrlc::set_handler(move || {
            if stop.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
        });
    }
    let bar = if io::stdout().is_terminal() {
        let bar = ProgressBar::new(episodes);
        bar.set_style(
            ProgressStyle::with_template(
                "{spinner} {pos}/{len} episodes [{bar:40}] {per_sec} eta {eta}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        bar
    } else {
        ProgressBar::hidden()
    };
    let mut log = match &mcap {
        Some(path) => Some(McapLog::create(path, &sc)?),
        None => None,
    };
    let progress = |n: u64| bar.set_position(n);
    let sc2 = Arc::clone(&sc);
    let mut on_records = |k: u64, records: &[sim::env::StepRecord]| -> Result<(), LogError> {
        if let Some(log) = &mut log {
            log.episode(&sc2, k, records, &stop)?;
        }
        Ok(())
    };
    let result = sim::rollout::run(Arc::clone(&sc), &cfg, &progress, &mut on_records, &stop)?;
    bar.finish_and_clear();
    if let Some(log) = log {
        log.finish().context("finishing the MCAP file")?;
    }
    let s = &result.summary;
    if json {
        writeln!(out, "{}", serde_json::to_string(s)?)?;
    } else {
        let log = mcap.as_deref().map(|path| (path, mcap_episodes.min(s.episodes)));
        print_summary(out, s, episodes, log)?;
    }
    Ok(())
}

/// The readable summary of a rollout (`--json` prints the same keys as JSON): `asked` is the
/// number of episodes asked for, `log` the MCAP file written and its episodes.
fn print_summary(
    out: &mut impl Write,
    s: &sim::Summary,
    asked: u64,
    log: Option<(&Path, u64)>,
) -> anyhow::Result<()> {
    writeln!(
        out,
        "scenario {}  shield {}  policy {}  seed {}  threads {}",
        s.scenario, s.shield, s.policy, s.seed, s.threads
    )?;
    if s.policy_noise > 0.0 {
        writeln!(out, "policy noise        {} (std per axis, fractions of u_max)", s.policy_noise)?;
    }
    if s.interrupted {
        writeln!(out, "interrupted after {} of {} episodes", s.episodes, asked)?;
    }
    writeln!(out, "guarantee           {}", s.guarantee)?;
    for l in &s.limitations {
        writeln!(out, "  not covered: {l}")?;
    }
    writeln!(out, "episodes            {}", s.episodes)?;
    if s.guarantee != "none" {
        let unproven = s.episodes - s.proven_episodes;
        writeln!(
            out,
            "proven starts       {} of {}{}",
            s.proven_episodes,
            s.episodes,
            if unproven > 0 {
                format!(" ({unproven} run as best effort: nothing is claimed for them)")
            } else {
                String::new()
            }
        )?;
    }
    writeln!(
        out,
        "satisfaction rate   {:.4}  ({} violated, judged by the STL monitor)",
        s.satisfaction_rate, s.violations
    )?;
    writeln!(out, "mean return         {:.3}", s.mean_return)?;
    writeln!(out, "mean robustness     {:.4}", s.mean_robustness)?;
    writeln!(out, "max lateness        {} steps", s.max_lateness_steps)?;
    writeln!(out, "min barrier         {:.4}", s.min_barrier)?;
    writeln!(out, "mean slack          {:.3e} per step", s.mean_slack)?;
    writeln!(out, "intervention rate   {:.4}", s.intervention_rate)?;
    if s.infeasible_steps > 0 {
        writeln!(out, "infeasible steps    {}", s.infeasible_steps)?;
    }
    writeln!(
        out,
        "throughput          {:.3e} steps/s ({} steps in {:.2} s)",
        s.steps_per_second, s.steps, s.wall_seconds
    )?;
    if let Some((path, logged)) = log {
        writeln!(
            out,
            "mcap                {} ({logged} episode{})",
            path.display(),
            if logged == 1 { "" } else { "s" }
        )?;
    }
    Ok(())
}
