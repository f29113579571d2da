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

/// Reads an optional `[f64; N]` with exactly its length (for `#[serde(default)]` fields).
pub fn optional_array<'de, D: Deserializer<'de>, const N: usize>(
    d: D,
) -> Result<Option<[f64; N]>, D::Error> {
    array(d).map(Some)
}

/// Reads an optional list of `[f64; N]` rows, each with exactly its length, naming the row
/// that has another.
pub fn optional_rows<'de, D: Deserializer<'de>, const N: usize>(
    d: D,
) -> Result<Option<Vec<[f64; N]>>, D::Error> {
    let rows = Vec::<Vec<f64>>::deserialize(d)?;
    rows.iter()
        .enumerate()
        .map(|(i, row)| {
            <[f64; N]>::try_from(row.as_slice()).map_err(|_| {
                D::Error::custom(format!(
                    "element {i} needs exactly {N} numbers, found {}",
                    row.len()
                ))
            })
        })
        .collect::<Result<Vec<_>, _>>()
        .map(Some)
}
