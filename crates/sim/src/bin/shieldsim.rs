//! `shieldsim`: check STL formulas, compute robustness over CSV traces (and, with the
//! simulator, run shielded rollouts).

use std::io::{self, BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use stl::Mode;

#[derive(Parser)]
#[command(name = "shieldsim", version, about = "STL shield simulator and monitor")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Parse a formula; print it normalised, with its horizon and signals.
    Check {
        /// The STL formula, e.g. `G[0,210] F[0,90] (charger1 | charger2)`.
        formula: String,
    },
    /// Robustness of a formula over a CSV trace (header: signal names; a `t` column is ignored).
    Robustness {
        /// The STL formula.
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

fn run(cli: Cli) -> anyhow::Result<()> {
    let stdout = io::stdout();
    let mut out = BufWriter::new(stdout.lock());
    match cli.command {
        Command::Check { formula } => {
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
                Some(t) => {
                    let rho = monitor.robustness_at(&columns, t, mode)?;
                    writeln!(out, "{rho}")?;
                }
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
