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

/// Writes `text` and a newline to stderr in one write, so that the lines of ranks which share
/// mpirun's stderr do not interleave within a line (`eprintln!` writes its pieces one by one).
/// A write that fails (stderr closed: `detune tune 2>&1 | head`) is dropped, where `eprintln!`
/// would panic and end the run: progress lines are never worth a run.
pub fn say_whole(text: &str) {
    use std::io::Write;
    let _ = std::io::stderr().write_all(format!("{text}\n").as_bytes());
}

/// `eprintln!` through [`say_whole`]: one write, and a closed stderr is not an error.
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::numerics::say_whole(&format!($($arg)*))
    };
}
pub(crate) use say;
