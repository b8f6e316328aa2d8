//! `shieldsim`: shielded rollouts of the STL case studies, scenario and formula checks, and
//! robustness over CSV traces.

use std::io::{self, BufWriter, IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use clap::builder::TypedValueParser as _;
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use sim::mcap_log::{LogError, McapLog};
use sim::rollout::RolloutConfig;
use sim::{Policy, Scenario};
use stl::Mode;

#[derive(Parser)]
#[command(name = "shieldsim", version, about = "STL shield simulator and monitor")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The shield modes by their names ([`shield::Mode`]'s, the one source for the CLI, the MCAP
/// log and Python), listed in `--help`.
/// `--policy`: the names of [`Policy`], parsed by its `FromStr` (the one source of its names).
fn policy() -> impl clap::builder::TypedValueParser<Value = Policy> {
    clap::builder::PossibleValuesParser::new(Policy::ALL.map(|p| p.name()))
        .try_map(|s| s.parse::<Policy>())
}

fn shield_mode() -> impl clap::builder::TypedValueParser<Value = shield::Mode> {
    clap::builder::PossibleValuesParser::new(shield::Mode::ALL.map(|m| m.name()))
        .try_map(|s| s.parse::<shield::Mode>())
}

#[derive(Subcommand)]
enum Command {
    /// Run episodes of a built-in policy with the shield in the loop and summarise them.
    Rollout(RolloutArgs),
    /// Parse a formula, or a scenario: print it normalised, its horizon, and for a scenario its
    /// tasks and the plan from a sampled start.
    Check {
        /// The STL formula, e.g. `G[0,210] F[0,90] (charger1 | charger2)`.
        #[arg(
            required_unless_present = "scenario",
            conflicts_with = "scenario",
            allow_hyphen_values = true
        )]
        formula: Option<String>,
        /// A preset (`case1`, `case2`) or a scenario file.
        #[arg(long)]
        scenario: Option<String>,
        /// Seed of the sampled start.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Step N environments in lockstep with random actions (the loop a vectorised learner
    /// runs, as pyshield.VectorEnv does) and report env-steps per second.
    Batch(BatchArgs),
    /// Robustness of a formula over a CSV trace (header: signal names; a `t` column is ignored).
    Robustness {
        /// The STL formula.
        #[arg(allow_hyphen_values = true)]
        formula: String,
        /// The CSV trace file.
        #[arg(long, value_name = "FILE.csv")]
        trace: PathBuf,
        /// Print only the value at this sample index.
        #[arg(long, value_name = "T")]
        at: Option<u64>,
        /// Cut windows at the last sample (RTAMT's convention) instead of requiring
        /// `t + horizon` samples; prints one value per sample.
        #[arg(long)]
        truncate: bool,
    },
}

/// What every simulation run takes.
#[derive(clap::Args)]
struct RunArgs {
    /// A preset (`case1`, `case2`) or a scenario file.
    #[arg(long, default_value = "case1")]
    scenario: String,
    /// The shield: the exact discrete-time shield, the paper's CBF-QP, or none.
    #[arg(long, value_parser = shield_mode(), default_value = "exact")]
    shield: shield::Mode,
    /// Worker threads, 1 to 256 (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=sim::MAX_THREADS as u64))]
    threads: Option<u64>,
    /// Seed of the RNG streams (episode k of a rollout uses the stream (seed, k, 0)).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print one JSON object instead of the readable summary.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct RolloutArgs {
    #[command(flatten)]
    run: RunArgs,
    /// Episodes to run, 1 to 100,000,000.
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..=sim::MAX_EPISODES))]
    episodes: u64,
    /// The learner.
    #[arg(long, value_parser = policy(), default_value = "random")]
    policy: Policy,
    /// Write an MCAP log (Foxglove) of the first episodes to this file.
    #[arg(long, value_name = "FILE")]
    mcap: Option<PathBuf>,
    /// How many episodes the MCAP log holds (with --mcap).
    #[arg(long, default_value_t = 1, value_name = "N", requires = "mcap")]
    mcap_episodes: u64,
}

#[derive(clap::Args)]
struct BatchArgs {
    #[command(flatten)]
    run: RunArgs,
    /// Environments stepped together, 1 to 1,048,576.
    #[arg(long, default_value_t = 4096, value_parser = clap::value_parser!(u64).range(1..=sim::MAX_ENVS as u64))]
    envs: u64,
    /// Batched steps to time (after one untimed warm-up step).
    #[arg(long, default_value_t = 300)]
    steps: u64,
}

/// An error whose text is already formatted (a caret diagnostic): printed as it is.
#[derive(Debug)]
struct Rendered(String);

impl std::fmt::Display for Rendered {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Rendered {}

fn parse(formula: &str) -> anyhow::Result<stl::Formula> {
    stl::parse(formula).map_err(|e| Rendered(e.render(formula)).into())
}

fn scenario(name: &str) -> anyhow::Result<Scenario> {
    Scenario::load(name).map_err(|e| Rendered(format!("error: {e}")).into())
}

fn check_scenario(out: &mut impl Write, name: &str, seed: u64) -> anyhow::Result<()> {
    let sc = Arc::new(scenario(name)?);
    writeln!(out, "scenario: {}", sc.name)?;
    writeln!(out, "spec:     {}", sc.spec)?;
    writeln!(out, "horizon:  {} steps (spec horizon {})", sc.horizon, sc.spec.horizon())?;
    let disturbance = match sc.disturbance {
        sim::scenario::Disturbance::UniformDisc => "uniform_disc",
        sim::scenario::Disturbance::Boundary => "boundary",
        sim::scenario::Disturbance::None => "none",
    };
    writeln!(out, "agent:    u_max {} d_max {} ({disturbance} disturbance)", sc.u_max, sc.d_max)?;
    let c = &sc.shield;
    writeln!(
        out,
        "shield:   gamma {:?} k_slack {:?} margin {:?} qp_margin {:?}",
        c.gamma, c.k_slack, c.margin, c.qp_margin
    )?;
    match sc.limitations.as_slice() {
        [] => writeln!(
            out,
            "guarantee: proven (exact shield: no episode from an accepted start violates the task)"
        )?,
        ls => {
            writeln!(out, "guarantee: best-effort (the exact shield's proof does not cover:)")?;
            for l in ls {
                writeln!(out, "  - {l}")?;
            }
        }
    }
    let at = |p: shield::Vec2| format!("({}, {})", p.x, p.y);
    for t in &sc.targets {
        let shape = match t.region.shape {
            shield::Shape::Disc { radius } => format!("disc of radius {radius}"),
            shield::Shape::Box { half } => format!("box of half sizes {} x {}", half.x, half.y),
            shield::Shape::Rounded { half, radius } => {
                format!("box of half sizes {} x {} rounded by {radius}", half.x, half.y)
            }
        };
        let motion = match t.motion {
            sim::scenario::Motion::Static(p) => format!("static at {}", at(p)),
            sim::scenario::Motion::Shuttle { from, to, speed, .. } => {
                format!("shuttle {} <-> {} at {speed} m/step", at(from), at(to))
            }
            sim::scenario::Motion::Circle { centre, radius, speed, phase } => format!(
                "circle around {} of radius {radius} at {speed} m/step from angle {phase}",
                at(centre)
            ),
            sim::scenario::Motion::RandomWalk { start, speed, turn } => format!(
                "random walk from {} at {speed} m/step turning up to {turn} rad/step",
                at(start)
            ),
            sim::scenario::Motion::Flee { start, speed } => {
                format!("flees the agent from {} at {speed} m/step", at(start))
            }
            sim::scenario::Motion::Pursue { start, speed } => {
                format!("pursues the agent from {} at {speed} m/step", at(start))
            }
        };
        writeln!(out, "target:   {} {shape}, v_max {}, {motion}", t.region.name, t.region.v_max)?;
    }
    let mut env = sim::Env::new(Arc::clone(&sc), shield::Mode::Exact)?;
    for (k, task) in env.shield().tasks().iter().enumerate() {
        writeln!(out, "task {k}:   {}  =>  {:?}", task.text, task.kind)?;
    }
    env.reset(seed, 0, 0)?;
    let x = env.agent();
    writeln!(out, "start:    ({:.3}, {:.3}), barrier {:.3}", x.x, x.y, env.shield().barrier(x))?;
    writeln!(out, "plan:")?;
    for e in env.shield().plan() {
        let region = &sc.targets[e.region()].region.name;
        let alts: Vec<&str> =
            e.regions.iter().map(|&r| sc.targets[r].region.name.as_str()).collect();
        writeln!(
            out,
            "  visit {region:<10} window [{}, {}]{}{}  (task {}, alternatives {})",
            e.release,
            e.deadline,
            if e.hold > 0 { format!(", hold {}", e.hold) } else { String::new() },
            if e.depart_at_deadline { ", leave at the deadline" } else { "" },
            e.task,
            alts.join("|")
        )?;
    }
    Ok(())
}

fn rollout(out: &mut impl Write, args: RolloutArgs) -> anyhow::Result<()> {
    let RolloutArgs {
        run: RunArgs { scenario: name, shield, threads, seed, json },
        episodes,
        policy,
        mcap,
        mcap_episodes,
    } = args;
    let sc = Arc::new(scenario(&name)?);
    let threads = sim::rollout::threads_or_all(threads.map(|t| t as usize));
    let cfg = RolloutConfig {
        episodes,
        policy,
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
        writeln!(
            out,
            "scenario {}  shield {}  policy {}  seed {}  threads {}",
            s.scenario, s.shield, s.policy, s.seed, s.threads
        )?;
        if s.interrupted {
            writeln!(out, "interrupted after {} of {} episodes", s.episodes, episodes)?;
        }
        writeln!(out, "guarantee           {}", s.guarantee)?;
        for l in &s.limitations {
            writeln!(out, "  not covered: {l}")?;
        }
        writeln!(out, "episodes            {}", s.episodes)?;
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
        if let Some(path) = &mcap {
            writeln!(
                out,
                "mcap                {} ({} episode{})",
                path.display(),
                mcap_episodes.min(s.episodes),
                if mcap_episodes == 1 { "" } else { "s" }
            )?;
        }
    }
    Ok(())
}

fn batch(w: &mut impl Write, args: BatchArgs) -> anyhow::Result<()> {
    use rand::{RngExt, SeedableRng};
    use sim::batch::{Batch, Outputs};

    let BatchArgs { run: RunArgs { scenario: name, shield, threads, seed, json }, envs: n, steps } =
        args;
    let sc = Arc::new(scenario(&name)?);
    let threads = sim::rollout::threads_or_all(threads.map(|t| t as usize));
    let u_max = sc.u_max;
    let mut b = Batch::new(Arc::clone(&sc), n as usize, shield, seed, threads)?;
    let mut out = Outputs::for_batch(&b);
    // A pool of random action batches, drawn before timing (as a learner's actions are given).
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let pool: Vec<Vec<f64>> = (0..16)
        .map(|_| (0..2 * n).map(|_| u_max * (2.0 * rng.random::<f64>() - 1.0)).collect())
        .collect();
    b.reset(Some(seed), &mut out.obs)?;
    let mut finished = 0;
    let mut timed = None;
    for k in 0..=steps {
        // Step 0 is an untimed warm-up (thread pool start, first allocations).
        if k == 1 {
            timed = Some(std::time::Instant::now());
        }
        b.step(&pool[k as usize % pool.len()], out.buffers(true))?;
        finished += b.take_finished().len();
    }
    let wall = timed.map_or(0.0, |t| t.elapsed().as_secs_f64());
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

fn run(cli: Cli) -> anyhow::Result<()> {
    let stdout = io::stdout();
    let mut out = BufWriter::new(stdout.lock());
    match cli.command {
        Command::Rollout(args) => rollout(&mut out, args)?,
        Command::Batch(args) => batch(&mut out, args)?,
        Command::Check { scenario: Some(name), seed, .. } => check_scenario(&mut out, &name, seed)?,
        // Without --scenario clap requires the formula.
        Command::Check { formula, .. } => {
            let formula = formula.unwrap_or_default();
            let f = parse(&formula)?;
            writeln!(out, "formula: {f}")?;
            writeln!(out, "horizon: {}", f.horizon())?;
            writeln!(out, "signals: {}", f.signals().join(", "))?;
        }
        Command::Robustness { formula, trace, at, truncate } => {
            let f = parse(&formula)?;
            let trace = sim::trace_csv::read(&trace)?;
            let mode = if truncate { Mode::Truncated } else { Mode::Strict };
            let monitor =
                stl::Monitor::new(&f, trace.names()).map_err(|e| Rendered(e.render(&formula)))?;
            let columns = trace.columns();
            match at {
                Some(t) => writeln!(out, "{}", monitor.robustness_at(&columns, t, mode)?)?,
                None => {
                    for rho in monitor.robustness(&columns, mode)? {
                        writeln!(out, "{rho}")?;
                    }
                }
            }
        }
    }
    out.flush().context("writing to stdout")?;
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let broken_pipe = e.chain().any(|c| {
                c.downcast_ref::<io::Error>()
                    .is_some_and(|io| io.kind() == io::ErrorKind::BrokenPipe)
            });
            if broken_pipe {
                return ExitCode::SUCCESS;
            }
            match e.downcast_ref::<Rendered>() {
                Some(r) => eprintln!("{r}"),
                None => eprintln!("error: {e:#}"),
            }
            ExitCode::from(2)
        }
    }
}
