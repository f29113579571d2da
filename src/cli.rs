//! Raw command-line flags (clap). They are turned into validated configuration
//! ([`crate::config`]) before any work runs; degrees and knots here, SI inside.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// detune: tune ship path-tracking controllers (MMG ship, iterative sliding-mode control,
/// differential evolution) on the CPU or a GPU.
#[derive(Debug, Parser)]
#[command(name = "detune", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run one controller on a scenario and print the SPEC §6 metrics.
    Simulate(SimulateArgs),
    /// Print a preset ship or a built-in scenario as TOML (a starting point for your own files).
    Show(ShowArgs),
}

/// Scenario selection shared by every closed-loop command.
#[derive(Debug, Clone, Args)]
pub struct ScenarioArgs {
    /// Built-in scenario name or a scenario TOML file.
    #[arg(long, default_value = "paper-circle")]
    pub scenario: String,
    /// Ship preset (container5446, kvlcc2) or a ship TOML file; default: the scenario's.
    #[arg(long)]
    pub ship: Option<String>,
    /// Run length [s] (overrides the scenario's simulation.duration_s).
    #[arg(long, allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// RK4 time step [s] (overrides simulation.dt_s). The chattering window is in steps, so
    /// dt changes M and J.
    #[arg(long, allow_negative_numbers = true)]
    pub dt: Option<f64>,
}

/// `detune simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// The scenario.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Controller gains k0,k1,k2,k3,k4,k5 (units 1/m, m/s, rad/s, 1/s, 1/s², s).
    #[arg(long, conflicts_with = "baseline", value_name = "K0,K1,K2,K3,K4,K5")]
    pub gains: Option<String>,
    /// Use the scenario's hand-tuned baseline gains (the default when --gains is absent).
    #[arg(long)]
    pub baseline: bool,
    /// Write summary.json and trajectory.csv into this folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the summary as JSON on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// What `detune show` prints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ShowKind {
    /// A ship preset (container5446, kvlcc2).
    Ship,
    /// A built-in scenario (paper-circle, ...).
    Scenario,
}

/// `detune show`.
#[derive(Debug, Args)]
pub struct ShowArgs {
    /// Ship or scenario.
    pub kind: ShowKind,
    /// Its name.
    pub name: String,
}
