//! Order statistics of small samples (timings, per-voyage differences), one definition for
//! every report.

/// The samples sorted ascending (NaNs last, by `total_cmp`).
pub fn sorted(samples: &[f64]) -> Vec<f64> {
    let mut s = samples.to_vec();
    s.sort_by(f64::total_cmp);
    s
}

/// The median of samples already sorted: the middle one, or the mean of the middle two; 0 for
/// none.
pub fn median_of_sorted(s: &[f64]) -> f64 {
    let n = s.len();
    match n {
        0 => 0.0,
        _ if n % 2 == 1 => s[n / 2],
        _ => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
}

#[cfg(test)]
mod tests {
    use super::{median_of_sorted, sorted};

    #[test]
    fn median_of_odd_even_and_empty_samples() {
        assert_eq!(median_of_sorted(&sorted(&[3.0, 1.0, 2.0])), 2.0);
        assert_eq!(median_of_sorted(&sorted(&[4.0, 1.0, 3.0, 2.0])), 2.5);
        assert_eq!(median_of_sorted(&[]), 0.0);
        assert_eq!(sorted(&[2.0, -1.0, 0.5]), vec![-1.0, 0.5, 2.0]);
    }
}
