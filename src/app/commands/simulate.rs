//! `detune simulate`: one closed-loop run of given (or baseline) gains, on the f64 reference
//! and optionally scored by another backend.

use super::print_stdout;
use crate::app::cli::SimulateArgs;
use crate::app::config::{parse_gains, scenario_with_checked_tables};
use crate::app::run_folder::RunFolder;
use crate::numerics::error::Result;
use crate::numerics::fs::write_atomic;
use crate::report::csv::write_trajectory;
use crate::report::summary::RunSummary;

/// Runs `detune simulate`.
pub fn simulate_command(args: &SimulateArgs) -> Result<()> {
    let sc = scenario_with_checked_tables(&args.scenario)?;
    let gains = match &args.gains {
        Some(text) => parse_gains(text)?,
        None => sc.spec.controller.baseline_gains,
    };
    let (reference, trajectory) = crate::experiment::tune::reference_run(&sc, &gains)?;
    let (cost, backend) = match args.backend {
        crate::app::cli::BackendChoice::Cpu => (reference, "cpu-f64".to_string()),
        choice => {
            let mut eval = crate::eval::Backend::from(choice).batch(&sc, 0)?;
            let name = eval.describe();
            crate::eval::backend::check_values(&name, "--gains", gains.as_genome())?;
            let mut counted = crate::eval::Counted::new(eval.as_mut());
            (counted.evaluate(gains.as_genome())?[0], name)
        }
    };
    let summary = RunSummary::new(&sc, gains, cost, &backend);
    if let Some(dir) = &args.out {
        let folder = RunFolder::create(dir, args.force, false)?;
        let dir = folder.path();
        // The scenario as it ran (flags applied), so `--scenario DIR/config.toml` repeats it.
        crate::app::resume::keep_scenario(dir, &sc)?;
        write_atomic(&dir.join("summary.json"), summary.to_json()?.as_bytes())?;
        write_trajectory(dir, "trajectory.csv", &trajectory)?;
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
