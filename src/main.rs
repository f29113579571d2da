//! The `detune` command line: parse, run, map errors to exit codes (2: usage or
//! configuration, 1: runtime).

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    // Parsed first: clap exits on --help and on bad flags, and would leave the folder behind.
    let cli = detune::app::cli::Cli::parse();
    let runtime_dir = private_runtime_dir();
    let code = run(cli);
    if let Some(dir) = runtime_dir {
        let _ = std::fs::remove_dir_all(dir);
    }
    code
}

/// Mesa's Vulkan drivers complain on stderr, twice, when `XDG_RUNTIME_DIR` is unset (a headless
/// box, a batch job), in words that read like detune's own error. When it is unset, point it at
/// a private folder for this process, before any thread starts; it is removed at exit.
fn private_runtime_dir() -> Option<std::path::PathBuf> {
    if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
        return None;
    }
    let dir = std::env::temp_dir().join(format!("detune-runtime-{}", std::process::id()));
    let mut builder = std::fs::DirBuilder::new();
    #[cfg(unix)]
    std::os::unix::fs::DirBuilderExt::mode(&mut builder, 0o700);
    builder.create(&dir).ok()?;
    std::env::set_var("XDG_RUNTIME_DIR", &dir);
    Some(dir)
}

fn run(cli: detune::app::cli::Cli) -> ExitCode {
    match detune::app::commands::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err @ detune::Error::Interrupted { .. }) => {
            detune::app::say_whole(&err.to_string());
            ExitCode::from(err.exit_code())
        }
        Err(err) => {
            let mut text = format!("error: {err}");
            let mut source = std::error::Error::source(&err);
            while let Some(cause) = source {
                // A message that already quotes its cause (`cannot read F: <why>`) is not
                // followed by that cause again.
                let why = cause.to_string();
                if !text.contains(&why) {
                    text += &format!("\n  caused by: {why}");
                }
                source = cause.source();
            }
            // One write: the ranks of an MPI job share mpirun's stderr.
            detune::app::say_whole(&text);
            ExitCode::from(err.exit_code())
        }
    }
}
