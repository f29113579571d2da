//! Counts and seeds taken as any Python int: PyO3's own conversion to an unsigned type refuses a
//! negative or oversized one with an `OverflowError` ("can't convert negative int to unsigned")
//! that names no keyword before Python 3.11 (and only in a note after), where every other bad
//! input is a `ValueError` naming its argument and the allowed range.

use pyo3::PyResult;

/// `value` of `keyword` as a count (rows, generations, threads, members: 0 or more; the call's
/// own checks then narrow the range, as the command line's do for its flags).
pub(crate) fn count(keyword: &str, value: i128) -> PyResult<usize> {
    usize::try_from(value).map_err(|_| out_of_range(keyword, value, usize::MAX as u128))
}

/// [`count`] of an optional keyword.
pub(crate) fn count_or_none(keyword: &str, value: Option<i128>) -> PyResult<Option<usize>> {
    value.map(|v| count(keyword, v)).transpose()
}

/// `value` of `keyword` as a seed: any of the 2^64 values of detune's generators.
pub(crate) fn seed(keyword: &str, value: i128) -> PyResult<u64> {
    u64::try_from(value).map_err(|_| out_of_range(keyword, value, u64::MAX as u128))
}

/// [`seed`] of an optional keyword.
pub(crate) fn seed_or_none(keyword: &str, value: Option<i128>) -> PyResult<Option<u64>> {
    value.map(|v| seed(keyword, v)).transpose()
}

fn out_of_range(keyword: &str, value: i128, max: u128) -> pyo3::PyErr {
    pyo3::exceptions::PyValueError::new_err(format!(
        "{keyword} = {value} is out of range: allowed 0 to {max}"
    ))
}
