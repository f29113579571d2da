//! The subcommands: each turns validated configuration into work and output.

pub mod adapt;
pub mod bench;
pub mod maneuver;
pub mod show;
pub mod simulate;
pub mod tune;
pub mod voyages;

use std::io::Write;
use std::path::Path;

use crate::app::cli::{Cli, Command};
use crate::numerics::error::{Error, Result};

/// Runs the command line.
pub fn run(cli: Cli) -> Result<()> {
    let result = match cli.command {
        Command::Simulate(args) => simulate::simulate_command(&args),
        Command::Show(args) => show::show_command(&args),
        Command::Maneuver(m) => maneuver::maneuver_command(&m),
        Command::Tune(args) if args.mpi => crate::app::cluster::tune(&args, false),
        Command::Compare(args) if args.mpi => crate::app::cluster::tune(&args, true),
        Command::Tune(args) => tune::tune_command(&args, false),
        Command::Compare(args) => tune::tune_command(&args, true),
        Command::Adapt(args) if args.mpi => crate::app::cluster::adapt(&args),
        Command::Adapt(args) => adapt::adapt_command(&args),
        Command::Bench(args) => bench::bench_command(&args),
    };
    // Work a signal abandoned where no command said more (a robust tune's out-of-sample
    // scoring, after its own files are written) still ends with the signal's exit code.
    result.map_err(|e| match e {
        crate::Error::Cancelled => {
            let (name, code) = crate::app::signals::received().unwrap_or(("a stop request", 130));
            crate::Error::Interrupted {
                code,
                message: format!("interrupted ({name}): the work in flight was abandoned"),
            }
        }
        other => other,
    })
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
