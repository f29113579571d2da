//! detune: tunes ship path-tracking controllers.
//!
//! A 3-DoF MMG ship in wind, waves and current follows a path under an iterative sliding-mode
//! controller; differential evolution chooses the controller's gains by scoring whole batches
//! of candidates on the CPU or a GPU. The modules are layers, each using only those listed
//! before it (an architecture test holds the rule; `docs/architecture.md` draws it):
//!
//! 1. [`numerics`]: the `Real` abstraction, units, counts and the input-error vocabulary;
//! 2. [`model`]: ship, sea, path, controller and cost, pure;
//! 3. [`sim`]: the closed loop, RK4, runs, trajectories, voyages and manoeuvres;
//! 4. [`scenario`]: scenario files, built-ins, ensembles of seas, compiling a scenario into
//!    simulation parameters;
//! 5. [`eval`] (batch evaluators: CPU, GPU) and [`de`] (the optimiser, a leaf that knows no
//!    ship);
//! 6. [`experiment`]: tune, robust tune, compare, adapt, bench as library functions;
//! 7. [`report`]: summaries, tables, CSV and figures;
//! 8. [`app`]: the command line.
//!
//! The model, its conventions and every decision the code relies on are in `docs/model.md`;
//! module docs cite its sections.

// Unit brackets in the docs ("[m]", "[rad/s]") follow the physics texts, not rustdoc links.
#![allow(
    rustdoc::broken_intra_doc_links,
    reason = "unit brackets such as [m] are not links"
)]

pub mod numerics;

pub mod model;

pub mod sim;

pub mod scenario;

pub mod de;
pub mod eval;

pub mod experiment;

pub mod report;

pub mod app;

pub use numerics::error::{Error, Result};
