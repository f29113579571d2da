//! Numerics, the bottom layer: the [`real::Real`] abstraction that lets one model source run
//! in f64, f32 and SIMD lanes, unit conversions and counts, and the error vocabulary every
//! layer above reports bad input with.

pub mod cancel;
pub mod error;
pub mod exact;
pub mod fs;
pub mod hash;
pub mod real;
pub mod stats;
pub mod units;

pub use units::{count, KNOT};
