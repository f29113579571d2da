//! The app layer: the `detune` command line. Raw clap flags ([`cli`]) are overlaid on the
//! files they name ([`config`]) and handed to the experiment layer; one thin file per command
//! ([`commands`]) writes what comes back.

pub mod cli;
pub mod cluster;
pub mod commands;
pub mod config;
pub mod fixed_gains;
pub mod progress;
pub mod resume;
pub mod robust;
pub mod run_folder;
pub mod signals;
pub mod voyages_folder;

/// Writes `text` and a newline to stderr in one write, so that the lines of ranks which share
/// mpirun's stderr do not interleave within a line (`eprintln!` writes its pieces one by one).
pub fn say_whole(text: &str) {
    use std::io::Write;
    let _ = std::io::stderr().write_all(format!("{text}\n").as_bytes());
}
