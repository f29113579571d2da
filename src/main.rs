//! The `detune` command line: parse, run, map errors to exit codes (2: usage or
//! configuration, 1: runtime).

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = detune::app::cli::Cli::parse();
    match detune::app::commands::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err @ detune::Error::Interrupted { .. }) => {
            eprintln!("{err}");
            ExitCode::from(err.exit_code())
        }
        Err(err) => {
            eprintln!("error: {err}");
            let mut source = std::error::Error::source(&err);
            while let Some(cause) = source {
                eprintln!("  caused by: {cause}");
                source = cause.source();
            }
            ExitCode::from(err.exit_code())
        }
    }
}
