//! Fixed-length arrays read from files with exactly their length: serde's own array reading
//! stops after N elements and the TOML reader does not object to the rest, so one number too
//! many would shift or vanish without a word.

use serde::de::{Deserializer, Error};
use serde::Deserialize;

/// Reads `[f64; N]`, refusing any other number of elements with a message that says how many
/// the field needs.
pub fn array<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
    let v = Vec::<f64>::deserialize(d)?;
    <[f64; N]>::try_from(v.as_slice())
        .map_err(|_| D::Error::custom(format!("needs exactly {N} numbers, found {}", v.len())))
}
