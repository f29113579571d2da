//! `detune bench`: validates the flags, runs [`crate::experiment::bench::run`] with progress on stderr, and
//! prints the table or the JSON report on stdout, also of the rows measured before a Ctrl-C.

use crate::app::cli::BenchArgs;
use crate::app::commands::print_stdout;
use crate::experiment::bench::{run, BenchConfig};
use crate::numerics::error::{Error, Result};

/// Runs `detune bench`.
pub fn bench_command(args: &BenchArgs) -> Result<()> {
    if args.mpi {
        return crate::app::cluster::bench(args);
    }
    let cfg = config(args)?.with_ensembles(&args.ensemble, args.ensemble_pop)?;
    // Ctrl-C ends the measuring after the row in flight; the rows measured are still printed.
    crate::app::signals::install()?;
    let report = run(&cfg, &mut |line| crate::numerics::say!("{line}"))?;
    if args.json {
        print_stdout(&(report.to_json()? + "\n"))?;
    } else {
        print_stdout(&report.table())?;
    }
    stopped_after(report.interrupted, report.rows.len())
}

/// The exit of a bench that a stop request ended after `rows` rows (printed already), or `Ok`.
pub fn stopped_after(interrupted: bool, rows: usize) -> Result<()> {
    if !interrupted {
        return Ok(());
    }
    let (name, code) = crate::app::signals::received().unwrap_or(("a stop request", 130));
    Err(Error::Interrupted {
        code,
        message: format!(
            "interrupted ({name}): the bench stopped after {rows} rows, printed above"
        ),
    })
}

/// The bench's flags checked, without the robust-tuning rows (`bench --mpi` has none).
pub fn config(args: &BenchArgs) -> Result<BenchConfig> {
    BenchConfig::new(
        &args.backend,
        &args.pop,
        args.duration,
        args.threads,
        args.reps,
    )
}
