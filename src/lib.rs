//! detune: tunes ship path-tracking controllers.
//!
//! A 3-DoF MMG ship ([`ship`]) in wind, waves and current ([`env`]) follows a path ([`path`])
//! under an iterative sliding-mode controller ([`control`]); the closed loop is integrated by
//! [`sim`] and scored by [`cost`]. Batches of controller gains are evaluated through the
//! [`eval::Evaluator`] seam. The contract is the project's SPEC (model, controller, cost,
//! optimiser and scenario); module docs cite its sections.

// Unit brackets in the docs ("[m]", "[rad/s]") follow the physics texts, not rustdoc links.
#![allow(
    rustdoc::broken_intra_doc_links,
    reason = "unit brackets such as [m] are not links"
)]

pub mod adapt;
pub mod bench;
pub mod cli;
pub mod commands;
pub mod config;
pub mod control;
pub mod cost;
pub mod de;
pub mod ensemble;
pub mod env;
pub mod error;
pub mod eval;
pub mod gpu;
pub mod maneuver;
pub mod path;
pub mod real;
pub mod report;
pub mod scenario;
pub mod ship;
pub mod sim;
pub mod voyage;

pub use error::{Error, Result};
