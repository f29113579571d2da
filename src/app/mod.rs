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

pub use crate::numerics::say_whole;
