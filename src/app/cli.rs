//! Raw command-line flags (clap). They are turned into validated configuration
//! ([`crate::app::config`]) before any work runs; degrees and knots here, SI inside.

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
    /// Run one controller on a scenario and print the docs/model.md §6 metrics.
    Simulate(SimulateArgs),
    /// Tune the ISMC gains k0..k5 with differential evolution.
    Tune(TuneArgs),
    /// The paper's experiment: baseline ISMC vs DE-tuned ISMC on one scenario, side by side.
    Compare(TuneArgs),
    /// Standard IMO manoeuvres (turning circle, zig-zag) with a prescribed rudder, calm water.
    #[command(subcommand)]
    Maneuver(ManeuverCommand),
    /// Re-tune the gains online along the voyage (receding-horizon DE) and compare with fixed
    /// baseline and offline-tuned gains.
    Adapt(AdaptArgs),
    /// Print a preset ship or a built-in scenario as TOML (a starting point for your own files).
    Show(ShowArgs),
    /// Measure evaluator throughput (instance-steps/s), DE overhead and the CPU's FLOP ceiling.
    Bench(BenchArgs),
}

/// Scenario selection shared by every closed-loop command.
#[derive(Debug, Clone, Default, Args)]
pub struct ScenarioArgs {
    /// Built-in scenario name or a scenario TOML file (default: paper-circle; for adapt:
    /// paper-circle-changing).
    #[arg(long)]
    pub scenario: Option<String>,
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
    /// Rudder-effort weight λ5 of the (δ/δ_max)² term (overrides cost.lambda[4]; the paper's J
    /// has none, 0).
    #[arg(long, allow_negative_numbers = true)]
    pub rudder_weight: Option<f64>,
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
    /// Write summary.json, trajectory.csv, the figures and config.toml (the scenario as run,
    /// which --scenario reads back) into this folder (new or empty, or a detune run folder with
    /// --force).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace detune's files in an existing detune run folder given with --out.
    #[arg(long, requires = "out")]
    pub force: bool,
    /// Print the summary as JSON on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Evaluator of J and the metrics: cpu (f64 reference), cpu-f32, gpu, auto. The time
    /// series is always the CPU f64 reference.
    #[arg(long, value_enum, default_value = "cpu")]
    pub backend: BackendChoice,
    /// With --out, do not write figures.
    #[arg(long)]
    pub no_plots: bool,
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

/// Which evaluator runs the batches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BackendChoice {
    /// The GPU when an adapter exists, else the CPU (f64).
    Auto,
    /// The CPU, f64 (the reference).
    Cpu,
    /// The CPU, f32 (the GPU's precision).
    CpuF32,
    /// The GPU (WGSL compute shader).
    Gpu,
}

impl BackendChoice {
    /// The choice that scores on the backend kind a run recorded (`cpu-f64`, `cpu-f32`,
    /// `gpu`; [`crate::eval::backend::kind_of`]), so that a resumed run continues on it.
    pub fn of_kind(kind: &str) -> Option<Self> {
        match kind {
            "cpu-f64" => Some(BackendChoice::Cpu),
            "cpu-f32" => Some(BackendChoice::CpuF32),
            "gpu" => Some(BackendChoice::Gpu),
            _ => None,
        }
    }
}

/// The DE flags of `tune`, `compare` and `adapt`, laid over the file's `[de]` table.
#[derive(Debug, Clone, Default, Args)]
pub struct DeFlags {
    /// Population size NP (tune: default 60; adapt: per re-tune, default 30).
    #[arg(long, value_parser = whole::<usize>, allow_negative_numbers = true)]
    pub pop: Option<usize>,
    /// Generations G (tune: default 50, the paper's; adapt: per re-tune, default 15).
    #[arg(long, value_parser = whole::<usize>, allow_negative_numbers = true)]
    pub generations: Option<usize>,
    /// Differential weight F (default 0.35, the paper's).
    #[arg(long, allow_negative_numbers = true)]
    pub f: Option<f64>,
    /// Crossover rate CR (default 0.85, the paper's).
    #[arg(long, allow_negative_numbers = true)]
    pub cr: Option<f64>,
    /// Mutation strategy: rand1bin (paper), best1bin, current-to-best1bin, jde.
    #[arg(long)]
    pub strategy: Option<String>,
    /// Seed of the optimiser's random generator (default 0).
    #[arg(long, value_parser = whole::<u64>, allow_negative_numbers = true)]
    pub seed: Option<u64>,
    /// Initial population: random (paper), lhs, sobol.
    #[arg(long)]
    pub init: Option<String>,
    /// Start from a purely random population, as in the paper (default: the baseline gains are
    /// member 0, so the tune never returns worse than the baseline).
    #[arg(long)]
    pub no_baseline: bool,
    /// Stop when the best J has not improved (relatively, by --stagnation-tol) for this many
    /// generations.
    #[arg(long, value_parser = whole::<usize>, allow_negative_numbers = true)]
    pub stagnation: Option<usize>,
    /// Relative improvement that counts for --stagnation (default 1e-6).
    #[arg(long, allow_negative_numbers = true)]
    pub stagnation_tol: Option<f64>,
    /// Stop as soon as a feasible member reaches this J.
    #[arg(long, allow_negative_numbers = true)]
    pub target_j: Option<f64>,
}

impl From<BackendChoice> for crate::eval::Backend {
    fn from(b: BackendChoice) -> Self {
        match b {
            BackendChoice::Auto => crate::eval::Backend::Auto,
            BackendChoice::Cpu => crate::eval::Backend::CpuF64,
            BackendChoice::CpuF32 => crate::eval::Backend::CpuF32,
            BackendChoice::Gpu => crate::eval::Backend::Gpu,
        }
    }
}

/// `detune tune` and `detune compare`.
#[derive(Debug, Args)]
pub struct TuneArgs {
    /// The scenario (a scenario file may carry a `[de]` table of DE settings).
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// DE settings.
    #[command(flatten)]
    pub de: DeFlags,
    /// Evaluator: auto (GPU if found, else CPU; with --resume, the backend the run was tuned
    /// on), cpu, cpu-f32, gpu.
    #[arg(long, value_enum, default_value = "auto")]
    pub backend: BackendChoice,
    /// CPU threads (default: all cores).
    #[arg(long, value_parser = whole::<usize>, allow_negative_numbers = true)]
    pub threads: Option<usize>,
    /// Run folder (default: a new folder under runs/): new or empty, or a detune run folder
    /// with --force.
    #[arg(long, conflicts_with = "resume")]
    pub out: Option<PathBuf>,
    /// Replace detune's files in an existing detune run folder given with --out.
    #[arg(long, requires = "out")]
    pub force: bool,
    /// Continue the run saved in this folder (same scenario and settings).
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Print the summary as JSON on stdout (progress still goes to stderr).
    #[arg(long)]
    pub json: bool,
    /// Print the effective scenario and DE settings as TOML (a file that round-trips) and exit.
    #[arg(long)]
    pub print_config: bool,
    /// Do not write figures.
    #[arg(long)]
    pub no_plots: bool,
    /// The ensemble of seas of a robust tune.
    #[command(flatten)]
    pub sea: EnsembleFlags,
    /// One tune over the ranks of an MPI job (`mpirun -n K detune tune --mpi ...`): rank 0
    /// runs the optimiser and writes the run folder, every rank scores a block of each
    /// generation on its own --backend and --threads (needs a build with `--features mpi`).
    #[arg(long)]
    pub mpi: bool,
    /// How --mpi sizes each rank's block of a generation: `equal`, or `measured` (in
    /// proportion to each rank's speed so far, for ranks of unequal speed).
    #[arg(long, default_value = "equal", requires = "mpi")]
    pub mpi_weights: String,
}

/// The flags of a robust tune, laid over the file's `[ensemble]` table.
#[derive(Debug, Clone, Default, Args)]
pub struct EnsembleFlags {
    /// Robust tuning: score every candidate over N seas drawn from the scenario's `[ensemble]`
    /// distributions (defaults around the paper's sea); reports out-of-sample results.
    #[arg(long, value_parser = whole::<usize>, allow_negative_numbers = true)]
    pub ensemble: Option<usize>,
    /// Seed of the ensemble draws (default 0).
    #[arg(long, value_parser = whole::<u64>, allow_negative_numbers = true)]
    pub ensemble_seed: Option<u64>,
    /// Aggregate of J over the ensemble: mean, worst, worst-decile (default mean).
    #[arg(long)]
    pub ensemble_statistic: Option<String>,
    /// Members of the fresh out-of-sample ensemble (default max(4 N, 32), at most 4096).
    #[arg(long, value_parser = whole::<usize>, allow_negative_numbers = true)]
    pub out_of_sample: Option<usize>,
}

/// `detune maneuver ...`.
#[derive(Debug, Subcommand)]
pub enum ManeuverCommand {
    /// Turning circle: rudder ramped to --rudder from a straight run.
    Turning(TurningArgs),
    /// |A|/|A| zig-zag: rudder ±|A|, heading threshold ±|A|, starboard first if A > 0.
    Zigzag(ZigzagArgs),
}

/// Options shared by the manoeuvres.
#[derive(Debug, Clone, Args)]
pub struct ManeuverCommon {
    /// Ship preset (container5446, kvlcc2) or a ship TOML file.
    #[arg(long, default_value = "container5446")]
    pub ship: String,
    /// Approach speed [kn]; default: the ship's trial speed (kvlcc2 15.5, container5446 20).
    #[arg(long, allow_negative_numbers = true)]
    pub speed_kn: Option<f64>,
    /// Rudder rate [deg/s]; default: the ship's (kvlcc2 1.76, container5446 2.32).
    #[arg(long, allow_negative_numbers = true)]
    pub rudder_rate: Option<f64>,
    /// RK4 time step [s].
    #[arg(long, default_value_t = 0.05, allow_negative_numbers = true)]
    pub dt: f64,
    /// Run length [s]; default: 40 ship lengths at the approach speed for a turning circle,
    /// 60 for a zig-zag.
    #[arg(long, allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Propeller rate [rps]; default: the self-propulsion rate at the approach speed.
    #[arg(long, allow_negative_numbers = true)]
    pub rps: Option<f64>,
    /// Write the time series (CSV), the result (JSON) and, for a ship from a file, its copy
    /// ship.toml into this folder (new or empty, or one detune wrote with --force).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace the run folder --out names if detune wrote it (only detune's files are
    /// deleted).
    #[arg(long)]
    pub force: bool,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

/// `detune maneuver turning`.
#[derive(Debug, Args)]
pub struct TurningArgs {
    /// Rudder angle [deg]; positive turns to starboard. Default 35, the IMO turning test's
    /// (MSC.137(76)), to starboard.
    #[arg(long, allow_negative_numbers = true)]
    pub rudder: Option<f64>,
    /// Common options.
    #[command(flatten)]
    pub common: ManeuverCommon,
}

/// `detune maneuver zigzag`.
#[derive(Debug, Args)]
pub struct ZigzagArgs {
    /// Rudder angle and heading threshold A [deg]; A > 0 starts to starboard. Default 10, the
    /// IMO 10/10 test (20 gives the 20/20 test).
    #[arg(long, allow_negative_numbers = true, default_value_t = 10.0)]
    pub angle: f64,
    /// Common options.
    #[command(flatten)]
    pub common: ManeuverCommon,
}

/// `detune adapt`.
#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("of_voyages").args(["voyages", "resume"]).multiple(true)))]
pub struct AdaptArgs {
    /// The scenario.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Re-tune every S seconds of simulated time (default 25).
    #[arg(long, allow_negative_numbers = true)]
    pub retune_every: Option<f64>,
    /// Horizon of each candidate's run [s] (default 600).
    #[arg(long, allow_negative_numbers = true)]
    pub horizon: Option<f64>,
    /// DE settings of every re-tune.
    #[command(flatten)]
    pub de: DeFlags,
    /// Perturb the optimiser's model by up to this fraction (hull derivatives, wind and current
    /// speed, wave height; default 0.1 for ±10 %, 0 gives it the plant itself). The departure
    /// and oracle tunes use the same model.
    #[arg(long, allow_negative_numbers = true)]
    pub model_mismatch: Option<f64>,
    /// Switch gains with a kick, as before 2026-12-18: keep the controller's integrator as it
    /// is at each re-tune, so σ2 = φ_e + k2·I jumps with k2 (by default it is rescaled so that
    /// σ2 stays continuous, in the plant and in every candidate's horizon).
    #[arg(long)]
    pub no_bumpless: bool,
    /// Leave the departure-tuned gains out of the re-tunes' populations: by default they take
    /// the place of one member other than the best in every re-tune, so that each re-tune
    /// weighs them against its own candidates.
    #[arg(long, conflicts_with = "anchor_departure")]
    pub no_anchor_departure: bool,
    /// Anchor the departure-tuned gains: the default since 2026-12-24, accepted so that the
    /// commands of earlier results still run.
    #[arg(long, hide = true)]
    pub anchor_departure: bool,
    /// Departure-tuned gains to compare with (default: tune them now on the sea known at
    /// departure, held for the whole voyage).
    #[arg(long, value_name = "K0,K1,K2,K3,K4,K5")]
    pub departure_gains: Option<String>,
    /// The oracle's offline-tuned gains to compare with (default: tune them now on the whole
    /// voyage, its sea changes foreseen).
    #[arg(long, value_name = "K0,K1,K2,K3,K4,K5")]
    pub offline_gains: Option<String>,
    /// Generations of the departure and oracle tunes (default 50, NP 60).
    #[arg(long, value_parser = whole::<usize>, allow_negative_numbers = true)]
    pub offline_generations: Option<usize>,
    /// Run N voyages instead of the scenario's own: departure seas drawn from the file's
    /// `[ensemble]` table, sea changes from its `[voyages]` table (defaults in docs/model.md
    /// §8.8), each with the four controllers, its own DE seeds and model error; reports the
    /// statistics and the paired differences (`voyages.json`, `voyages.csv`).
    #[arg(long, value_parser = whole::<usize>, allow_negative_numbers = true, conflicts_with_all = ["departure_gains", "offline_gains"])]
    pub voyages: Option<usize>,
    /// Seed of the voyages' draws: the departure seas and the changes (default: the file's, or
    /// 0).
    #[arg(long, value_parser = whole::<u64>, allow_negative_numbers = true, requires = "voyages")]
    pub voyage_seed: Option<u64>,
    /// With --voyages: take each voyage's departure and oracle gains from the `voyages.json`
    /// of an earlier run of the same voyages (same draws, model mismatch, DE seed and fixed
    /// tunes' budget) instead of tuning them again, so a sweep of the re-tuning settings tunes
    /// them once.
    #[arg(long, value_name = "DIR", requires = "voyages")]
    pub fixed_from: Option<PathBuf>,
    /// With --voyages: share the voyages over the ranks of an MPI job (`mpirun -n K detune
    /// adapt --voyages N --mpi ...`, K at most N): voyage i sails on rank i mod K with its own
    /// --backend and --threads, and rank 0 gathers the outcomes and writes the run folder, as
    /// one process would (needs a build with `--features mpi`).
    #[arg(long, requires = "of_voyages")]
    pub mpi: bool,
    /// Continue the `adapt --voyages` run in DIR, stopped before all its voyages finished:
    /// every setting comes from the folder, the voyages it finished are kept and the others
    /// sailed, so it ends with the report of a run never stopped. Only --threads, --backend
    /// (of the run's kind), --mpi, --json, --no-plots, --voyages with a larger count (which
    /// extends the run by the voyages a run of that count adds), and, for a folder written
    /// before folders held their config.toml, --scenario, may be given with it.
    #[arg(long, value_name = "DIR", conflicts_with_all = RESUME_FIXES)]
    pub resume: Option<PathBuf>,
    /// Evaluator of the re-tunes' horizons: cpu (f64 reference; the default), cpu-f32, gpu
    /// (lanes start from the snapshot; with --voyages, a generation of every voyage in one
    /// dispatch), auto (a GPU if one is found that is not CPU-emulated, else cpu). The offline
    /// tunes and the voyages themselves always run on the CPU in f64. With --resume: the
    /// run's.
    #[arg(long, value_enum)]
    pub backend: Option<BackendChoice>,
    /// CPU threads (default: all cores).
    #[arg(long, value_parser = whole::<usize>, allow_negative_numbers = true)]
    pub threads: Option<usize>,
    /// Run folder (default: a new folder under runs/): new or empty, or a detune run folder
    /// with --force.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace detune's files in an existing detune run folder given with --out.
    #[arg(long, requires = "out")]
    pub force: bool,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Do not write figures.
    #[arg(long)]
    pub no_plots: bool,
}

/// The flags of `adapt` that define a run of voyages, which `adapt --resume` takes from its
/// folder instead.
const RESUME_FIXES: [&str; 28] = [
    "ship",
    "duration",
    "dt",
    "rudder_weight",
    "retune_every",
    "horizon",
    "pop",
    "generations",
    "f",
    "cr",
    "strategy",
    "seed",
    "init",
    "no_baseline",
    "stagnation",
    "stagnation_tol",
    "target_j",
    "model_mismatch",
    "no_bumpless",
    "no_anchor_departure",
    "anchor_departure",
    "departure_gains",
    "offline_gains",
    "offline_generations",
    "voyage_seed",
    "fixed_from",
    "out",
    "force",
];

/// `detune bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Backends: all (every backend this build has), cpu (cpu-f64 and cpu-f32), gpu, or one of
    /// cpu-f64, cpu-f32, cpu-scalar (the scalar f64 reference).
    #[arg(long, default_value = "all")]
    pub backend: String,
    /// Populations NP, comma-separated.
    #[arg(long, default_value = "64,256,1024,4096,16384,65536")]
    pub pop: String,
    /// Simulated duration of every run [s] (default 1500 s up to NP 1024, shorter above so the
    /// whole bench stays within a few minutes).
    #[arg(long, allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// CPU threads (default: all cores); a one-thread row is measured too, for the scaling.
    #[arg(long, value_parser = whole::<usize>, allow_negative_numbers = true)]
    pub threads: Option<usize>,
    /// Timed generations per row after one warm-up (default 5, or 3 when a generation takes
    /// longer than 2 s).
    #[arg(long, value_parser = whole::<usize>, allow_negative_numbers = true)]
    pub reps: Option<usize>,
    /// Robust-tuning rows: ensemble sizes (seas per candidate), comma-separated, or `none`.
    #[arg(long, default_value = "64")]
    pub ensemble: String,
    /// Population of the robust-tuning rows.
    #[arg(long, value_parser = whole::<usize>, allow_negative_numbers = true, default_value_t = 64)]
    pub ensemble_pop: usize,
    /// Print the report as JSON on stdout (progress still goes to stderr).
    #[arg(long)]
    pub json: bool,
    /// Over the ranks of an MPI job (`mpirun -n K detune bench --mpi --backend cpu-f64
    /// --threads T`): the cluster's generation time and its exchange apart from evaluation, on
    /// the candidates `detune bench` times (needs `--features mpi`).
    #[arg(long)]
    pub mpi: bool,
    /// How --mpi sizes each rank's block: `equal` or `measured` (as `tune --mpi-weights`).
    #[arg(long, default_value = "equal", requires = "mpi")]
    pub mpi_weights: String,
}

/// A whole-number flag's value. clap's own parser reads `--pop -3` as an unknown flag `-3` and
/// answers `1.5` with "invalid digit found in string"; this one says what the flag takes, and
/// the flag's own range is checked where its value is used. For the unsigned types of the
/// flags (`u64`, `usize`).
fn whole<T: TryFrom<u128>>(text: &str) -> Result<T, String> {
    let text = text.trim();
    let text = text.strip_prefix('+').unwrap_or(text);
    let bits = 8 * std::mem::size_of::<T>().min(8);
    let too_large = || format!("at most {}", u128::from(u64::MAX) >> (64 - bits));
    if !text.is_empty() && text.bytes().all(|b| b.is_ascii_digit()) {
        let n: u128 = text.parse().map_err(|_| too_large())?;
        T::try_from(n).map_err(|_| too_large())
    } else {
        Err("expected a whole number ≥ 0".into())
    }
}
