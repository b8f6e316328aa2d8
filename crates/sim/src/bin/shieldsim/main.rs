//! `shieldsim`: shielded rollouts of the STL case studies, scenario and formula checks, and
//! robustness over CSV traces. Here the command line and the dispatch; each command's work and
//! its printing in a module of its own.

mod batch;
mod check;
mod rollout;

use std::io::{self, BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::builder::TypedValueParser as _;
use clap::{Parser, Subcommand};
use sim::Scenario;
use stl::Mode;

#[derive(Parser)]
#[command(name = "shieldsim", version, about = "STL shield simulator and monitor")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The shield modes by their names ([`shield::Mode`]'s, the one source for the CLI, the MCAP
/// log and Python), listed in `--help`.
fn shield_mode() -> impl clap::builder::TypedValueParser<Value = shield::Mode> {
    clap::builder::PossibleValuesParser::new(shield::Mode::ALL.map(|m| m.name()))
        .try_map(|s| s.parse::<shield::Mode>())
}

#[derive(Subcommand)]
enum Command {
    /// Run episodes of a built-in policy or a trained actor with the shield in the loop and
    /// summarise them.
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
    /// Merge the --json summaries of shards of one rollout (consecutive --first-episode
    /// ranges) into the summary of the whole: counts and exact sums added, no mean of means.
    Merge {
        /// Files with one JSON summary each (`-` for lines of stdin).
        #[arg(required = true, value_name = "SUMMARY.json")]
        files: Vec<PathBuf>,
    },
    /// Robustness of a formula over a CSV trace (header: signal names; a `t` column holds the
    /// time stamps: ignored, or checked against `--period`).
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
        /// Seconds between samples: interval bounds may then be times (`F[0.5s, 2s]`), and
        /// the time column's steps are checked against it (`--tolerance`).
        #[arg(long, value_name = "SECONDS")]
        period: Option<f64>,
        /// The unit of bounds written without one (`s`, `ms`, `us`, `ns`; needs `--period`).
        #[arg(long, value_name = "UNIT")]
        unit: Option<String>,
        /// The name of the time-stamp column.
        #[arg(long, value_name = "NAME", default_value = "t")]
        time: String,
        /// Allowed relative deviation of a time step from `--period` (as RTAMT's
        /// `set_sampling_period`); steps outside it are counted on stderr.
        #[arg(long, value_name = "FRACTION", default_value_t = 0.1)]
        tolerance: f64,
        /// Print `time,robustness` pairs (the time column's stamps, or the sample index).
        #[arg(long)]
        with_time: bool,
        /// RTAMT's meaning of until, since and unless (their left operand not asked at the
        /// witness); RTAMT's iff and xor are refused.
        #[arg(long)]
        rtamt: bool,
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
    /// Index of the first episode (episode k runs on the RNG stream (seed, k, 0)): a shard of
    /// a larger rollout, whose --json summaries `shieldsim merge` adds up.
    #[arg(long, default_value_t = 0, value_name = "K")]
    first_episode: u64,
    /// The learner: a built-in policy (zero, random, goal, adversarial) or a policy file
    /// exported by pyshield.export_policy (FILE.safetensors).
    #[arg(long, default_value = "random", value_name = "NAME|FILE")]
    policy: String,
    /// Gaussian exploration noise on each action axis (standard deviation, in fractions of
    /// u_max), drawn from the episode's RNG stream.
    #[arg(long, default_value_t = 0.0, value_name = "STD")]
    policy_noise: f64,
    /// Run a policy file on a scenario other than the one it was trained on (the observation
    /// size must still match).
    #[arg(long)]
    any_scenario: bool,
    /// Write an MCAP log (Foxglove) of the first episodes to this file.
    #[arg(long, value_name = "FILE")]
    mcap: Option<PathBuf>,
    /// How many episodes the MCAP log holds (with --mcap).
    #[arg(long, default_value_t = 1, value_name = "N", requires = "mcap")]
    mcap_episodes: u64,
    /// The world: the scenario's disturbance and motions, or `adversarial`, where the
    /// disturbance and every region's moves are chosen after the shield has acted, each the
    /// worst of several candidates for the state it leads to (for testing the guarantee).
    #[arg(long, default_value = "scenario", value_parser = ["scenario", "adversarial"])]
    world: String,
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

fn run(cli: Cli) -> anyhow::Result<()> {
    let stdout = io::stdout();
    let mut out = BufWriter::new(stdout.lock());
    match cli.command {
        Command::Rollout(args) => rollout::rollout(&mut out, args)?,
        Command::Batch(args) => batch::batch(&mut out, args)?,
        Command::Merge { files } => {
            let mut parts = Vec::new();
            for f in &files {
                let text = if f.as_os_str() == "-" {
                    io::read_to_string(io::stdin()).context("reading stdin")?
                } else {
                    std::fs::read_to_string(f)
                        .with_context(|| format!("reading {}", f.display()))?
                };
                for (i, line) in text.lines().filter(|l| !l.trim().is_empty()).enumerate() {
                    let s: sim::Summary = serde_json::from_str(line).with_context(|| {
                        format!(
                            "{} line {}: not a shieldsim rollout --json summary",
                            f.display(),
                            i + 1
                        )
                    })?;
                    parts.push(s);
                }
            }
            writeln!(out, "{}", serde_json::to_string(&sim::Summary::merge(&parts)?)?)?;
        }
        Command::Check { scenario: Some(name), seed, .. } => {
            check::check_scenario(&mut out, &name, seed)?
        }
        // Without --scenario clap requires the formula.
        Command::Check { formula, .. } => {
            let formula = formula.unwrap_or_default();
            let f = parse(&formula)?;
            writeln!(out, "formula: {f}")?;
            writeln!(out, "horizon: {}", f.horizon())?;
            writeln!(out, "signals: {}", f.signals().join(", "))?;
        }
        Command::Robustness {
            formula,
            trace,
            at,
            truncate,
            period,
            unit,
            time,
            tolerance,
            with_time,
            rtamt,
        } => {
            let unit = match unit.as_deref() {
                None => None,
                Some(u) => Some(stl::TimeUnit::from_name(u).ok_or_else(|| {
                    Rendered(format!("error: --unit {u}: not one of s, ms, us, ns"))
                })?),
            };
            if unit.is_some() && period.is_none() {
                return Err(Rendered("error: --unit needs --period".into()).into());
            }
            if !(0.0..=1.0).contains(&tolerance) {
                return Err(
                    Rendered(format!("error: --tolerance {tolerance}: not in [0, 1]")).into()
                );
            }
            let options = stl::ParseOptions { sampling_period: period, unit, rtamt };
            let f =
                stl::parse_with(&formula, &options).map_err(|e| Rendered(e.render(&formula)))?;
            let (trace, stamps) = sim::trace_csv::read_timed(&trace, &time)?;
            if let (Some(p), Some(ts)) = (period, &stamps) {
                let off =
                    ts.windows(2).filter(|w| ((w[1] - w[0]) - p).abs() > tolerance * p).count();
                if off > 0 {
                    eprintln!(
                        "warning: {off} of {} time steps differ from the period {p} s by more \
                         than {}%",
                        ts.len() - 1,
                        tolerance * 100.0
                    );
                }
            }
            let mode = if truncate { Mode::Truncated } else { Mode::Strict };
            let monitor =
                stl::Monitor::new(&f, trace.names()).map_err(|e| Rendered(e.render(&formula)))?;
            let columns = trace.columns();
            let stamp = |t: usize| stamps.as_ref().map_or(t as f64, |s| s[t]);
            match at {
                Some(t) => {
                    let rho = monitor.robustness_at(&columns, t, mode)?;
                    if with_time {
                        let at = usize::try_from(t).map_or(f64::NAN, stamp);
                        writeln!(out, "{at},{rho}")?;
                    } else {
                        writeln!(out, "{rho}")?;
                    }
                }
                None => {
                    for (t, rho) in monitor.robustness(&columns, mode)?.into_iter().enumerate() {
                        if with_time {
                            writeln!(out, "{},{rho}", stamp(t))?;
                        } else {
                            writeln!(out, "{rho}")?;
                        }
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
