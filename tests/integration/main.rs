//! Integration tests: one binary, so the heavy dependencies link once.

#[macro_use]
mod common;

mod absurd_input;
mod adapt;
mod architecture;
mod cli;
mod closed_loop;
mod controller;
mod de;
mod ensemble;
#[cfg(feature = "gpu")]
mod gpu;
mod lanes;
mod messages;
mod mutation;
mod physics;
mod plots;
mod run_folder;
#[path = "../shared/signal_at_line.rs"]
mod signal_at_line;
mod tune;
mod validation;
mod voyages;
mod voyages_resume;
