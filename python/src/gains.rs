//! Gain vectors from Python: any array-like of numbers, shaped `(6,)` or `(N, 6)`, checked as
//! the command line checks `--gains` and named by the argument and row that carried them.

use detune::model::control::Gains;
use detune::scenario::validate_gains;
use numpy::{AllowTypeChange, PyArrayLikeDyn};
use pyo3::prelude::*;

use crate::errors::{to_py, value_error};

/// Genes per gain vector.
const GENES: usize = detune::eval::GENES;

/// The rows and the row-major genes of `gains`; `single` allows one vector only.
pub(crate) fn gains_rows(
    gains: &Bound<'_, PyAny>,
    argument: &str,
    single: bool,
) -> PyResult<(usize, Vec<f64>)> {
    let expected = if single { "(6,)" } else { "(N, 6) or (6,)" };
    let array: PyArrayLikeDyn<'_, f64, AllowTypeChange> = gains.extract().map_err(|_| {
        value_error(
            argument,
            format!("expected an array of numbers shaped {expected}"),
        )
    })?;
    let view = array.as_array();
    let shape = view.shape().to_vec();
    let rows = match shape.as_slice() {
        [GENES] => 1,
        [rows, GENES] if !single || *rows == 1 => *rows,
        _ => {
            return Err(value_error(
                argument,
                format!(
                    "shape ({}) is not {expected} (k0..k5 per row)",
                    shape
                        .iter()
                        .map(|n| n.to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ))
        }
    };
    let genes: Vec<f64> = view.iter().copied().collect();
    for (r, row) in genes.chunks_exact(GENES).enumerate() {
        let mut k = [0.0; GENES];
        k.copy_from_slice(row);
        let name = if rows == 1 && single {
            argument.to_string()
        } else {
            format!("{argument}[{r}]")
        };
        validate_gains(&name, &Gains(k)).map_err(to_py)?;
    }
    Ok((rows, genes))
}
