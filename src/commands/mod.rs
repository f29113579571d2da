//! The subcommands: each turns validated configuration into work and output.

pub mod tune;

use std::io::Write;
use std::path::Path;

use crate::cli::{Cli, Command, ShowArgs, ShowKind, SimulateArgs};
use crate::config::{parse_gains, scenario_from_args};
use crate::error::{Error, Result};
use crate::report::summary::{write_atomic, RunSummary};
use crate::sim::{simulate, SimParams, Trajectory};

/// Runs the command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Simulate(args) => simulate_command(&args),
        Command::Show(args) => show_command(&args),
        Command::Tune(args) => tune::tune_command(&args, false),
        Command::Compare(args) => tune::tune_command(&args, true),
    }
}

/// Creates `dir` (and parents).
pub fn ensure_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))
}

/// Prints to stdout; a closed pipe is not an error worth reporting.
pub fn print_stdout(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => Err(Error::io(Path::new("<stdout>"), e)),
    }
}

fn simulate_command(args: &SimulateArgs) -> Result<()> {
    let sc = scenario_from_args(&args.scenario)?;
    let gains = match &args.gains {
        Some(text) => parse_gains(text)?,
        None => sc.spec.controller.baseline_gains,
    };
    let params = SimParams::<f64>::new(&sc)?;
    let mut trajectory = Trajectory::default();
    let cost = simulate(&params, &gains, &mut trajectory);
    let summary = RunSummary::new(&sc, gains, cost, "cpu-f64");
    if let Some(dir) = &args.out {
        ensure_dir(dir)?;
        write_atomic(&dir.join("summary.json"), summary.to_json()?.as_bytes())?;
        let mut csv = Vec::new();
        trajectory
            .write_csv(&mut csv)
            .map_err(|e| Error::io(&dir.join("trajectory.csv"), e))?;
        write_atomic(&dir.join("trajectory.csv"), &csv)?;
    }
    if args.json {
        print_stdout(&(summary.to_json()? + "\n"))
    } else {
        print_stdout(&summary.table())
    }
}

fn show_command(args: &ShowArgs) -> Result<()> {
    let text = match args.kind {
        ShowKind::Ship => {
            let ship = crate::ship::presets::preset(&args.name)?;
            toml::to_string(&ship).map_err(|e| Error::Runtime(format!("cannot write TOML: {e}")))?
        }
        ShowKind::Scenario => crate::scenario::ScenarioSpec::builtin(&args.name)?.to_toml()?,
    };
    print_stdout(&text)
}
