//! The subcommands: each turns validated configuration into work and output.

pub mod adapt;
pub mod bench;
pub mod tune;

use std::io::Write;
use std::path::Path;

use crate::app::cli::{
    Cli, Command, ManeuverCommand, ManeuverCommon, ShowArgs, ShowKind, SimulateArgs,
};
use crate::app::config::{parse_gains, scenario_from_args};
use crate::numerics::error::{Error, Result};
use crate::report::summary::{write_atomic, RunSummary};
use crate::sim::maneuver::{
    turning_run, zigzag_run, ManeuverSeries, TurningOptions, ZigzagOptions,
};
use crate::sim::Trajectory;

/// Runs the command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Simulate(args) => simulate_command(&args),
        Command::Show(args) => show_command(&args),
        Command::Maneuver(m) => maneuver_command(&m),
        Command::Tune(args) => tune::tune_command(&args, false),
        Command::Compare(args) => tune::tune_command(&args, true),
        Command::Adapt(args) => adapt::adapt_command(&args),
        Command::Bench(args) => bench::bench_command(&args),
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
    let voyage = crate::sim::voyage::Voyage::<f64>::new(&sc)?;
    let mut trajectory = Trajectory::default();
    let reference = voyage.simulate(&gains, &mut trajectory);
    let (cost, backend) = match args.backend {
        crate::app::cli::BackendChoice::Cpu => (reference, "cpu-f64".to_string()),
        choice => {
            let mut eval = crate::eval::Backend::from(choice).batch(&sc, 0)?;
            let name = eval.describe();
            let mut counted = crate::eval::Counted::new(eval.as_mut());
            (counted.evaluate(&gains)?[0], name)
        }
    };
    let summary = RunSummary::new(&sc, gains, cost, &backend);
    if let Some(dir) = &args.out {
        ensure_dir(dir)?;
        write_atomic(&dir.join("summary.json"), summary.to_json()?.as_bytes())?;
        let mut csv = Vec::new();
        trajectory
            .write_csv(&mut csv)
            .map_err(|e| Error::io(&dir.join("trajectory.csv"), e))?;
        write_atomic(&dir.join("trajectory.csv"), &csv)?;
        if !args.no_plots {
            let label = if args.gains.is_some() {
                "ISMC (given gains)"
            } else {
                "ISMC (baseline gains)"
            };
            crate::report::figures::write_runs(
                dir,
                &sc,
                &[crate::report::plot::Series {
                    label,
                    traj: &trajectory,
                }],
            )?;
        }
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
            let ship = crate::model::ship::presets::preset(&args.name)?;
            toml::to_string(&ship).map_err(|e| Error::Runtime(format!("cannot write TOML: {e}")))?
        }
        ShowKind::Scenario => crate::scenario::ScenarioSpec::builtin(&args.name)?.to_toml()?,
    };
    print_stdout(&text)
}

fn apply_common(common: &ManeuverCommon, speed: &mut f64, rate: &mut f64, dt: &mut f64) {
    if let Some(v) = common.speed_kn {
        *speed = v;
    }
    if let Some(v) = common.rudder_rate {
        *rate = v;
    }
    *dt = common.dt;
}

fn maneuver_command(cmd: &ManeuverCommand) -> Result<()> {
    let (common, json, series, table) = match cmd {
        ManeuverCommand::Turning(a) => {
            let ship = crate::scenario::load_ship(&a.common.ship, None)?;
            let mut opts = TurningOptions::for_ship(&ship).with_rudder(a.rudder);
            apply_common(
                &a.common,
                &mut opts.speed_kn,
                &mut opts.rudder_rate_degs,
                &mut opts.dt_s,
            );
            let run = turning_run::<f64>(&ship, &opts)?;
            let r = &run.result;
            let l = ship.lpp;
            let table = format!(
                "{} turning circle, rudder {:+} deg at {} deg/s, {} kn, {:.4} rps (self-propulsion), dt {} s\n\
                 advance            {:9.1} m  ({:.3} L)\n\
                 transfer           {:9.1} m  ({:.3} L)\n\
                 tactical diameter  {:9.1} m  ({:.3} L)\n\
                 steady diameter    {:9.1} m  ({:.3} L)\n\
                 speed loss         {:9.1} %\n",
                ship.name, opts.rudder_deg, opts.rudder_rate_degs, opts.speed_kn, r.propeller_rps, opts.dt_s,
                r.advance_m, r.advance_m / l, r.transfer_m, r.transfer_m / l,
                r.tactical_diameter_m, r.tactical_diameter_m / l,
                r.steady_diameter_m, r.steady_diameter_m / l, r.speed_loss_pct
            );
            let json =
                serde_json::to_string_pretty(r).map_err(|e| Error::Runtime(e.to_string()))?;
            (&a.common, json, run.series, table)
        }
        ManeuverCommand::Zigzag(a) => {
            let ship = crate::scenario::load_ship(&a.common.ship, None)?;
            let mut opts = ZigzagOptions::for_ship(&ship, a.angle);
            apply_common(
                &a.common,
                &mut opts.speed_kn,
                &mut opts.rudder_rate_degs,
                &mut opts.dt_s,
            );
            let run = zigzag_run::<f64>(&ship, &opts)?;
            let r = &run.result;
            let table = format!(
                "{} {}/{} zig-zag ({} first) at {} deg/s, {} kn, {:.4} rps (self-propulsion), dt {} s\n\
                 first overshoot    {:8.2} deg\n\
                 second overshoot   {:8.2} deg\n\
                 first reversal     {:8.1} s\n\
                 second reversal    {:8.1} s\n",
                ship.name, opts.rudder_deg.abs(), opts.heading_deg,
                if opts.rudder_deg > 0.0 { "starboard" } else { "port" },
                opts.rudder_rate_degs, opts.speed_kn, r.propeller_rps, opts.dt_s,
                r.first_overshoot_deg, r.second_overshoot_deg, r.first_reversal_s, r.second_reversal_s
            );
            let json =
                serde_json::to_string_pretty(r).map_err(|e| Error::Runtime(e.to_string()))?;
            (&a.common, json, run.series, table)
        }
    };
    if let Some(dir) = &common.out {
        ensure_dir(dir)?;
        write_atomic(&dir.join("maneuver.json"), json.as_bytes())?;
        write_series(&series, &dir.join("maneuver.csv"))?;
    }
    if common.json {
        print_stdout(&(json + "\n"))
    } else {
        print_stdout(&table)
    }
}

fn write_series(series: &ManeuverSeries, path: &Path) -> Result<()> {
    let mut buf = Vec::new();
    series
        .write_csv(&mut buf, 1)
        .map_err(|e| Error::io(path, e))?;
    write_atomic(path, &buf)
}
