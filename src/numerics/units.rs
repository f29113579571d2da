//! Units at the interface (knots) and counts of steps, members and samples.

/// Metres per second in one knot.
pub const KNOT: f64 = 1852.0 / 3600.0;

/// A non-negative count from a real (a number of steps, members, samples), rounded to nearest.
/// Callers pass validated, bounded values; a negative or non-finite one saturates (to 0 or
/// `usize::MAX`), which is Rust's defined float-to-integer conversion.
#[allow(
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss,
    reason = "validated, bounded counts; the conversion saturates by definition"
)]
pub fn count(x: f64) -> usize {
    x.round() as usize
}
