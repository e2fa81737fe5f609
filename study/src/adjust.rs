//! Adjusted p-values for a family of tests (one table, or the survey's
//! items): Holm's step-down and Benjamini–Hochberg's false discovery rate.
//! A NaN p (a test that could not be computed) stays NaN and is not part
//! of the family.

/// Holm–Bonferroni adjusted p-values, in the order given.
///
/// As statsmodels' `multipletests(p, method='holm')`: the i-th smallest of
/// m p-values (from 0) is multiplied by m − i, then made non-decreasing
/// along the sorted order (a larger p is never adjusted below a smaller
/// one) and capped at 1.
pub fn holm(p: &[f64]) -> Vec<f64> {
    let (mut adjusted, order) = family(p);
    let m = order.len();
    let mut running_max: f64 = 0.0;
    for (rank, &i) in order.iter().enumerate() {
        running_max = running_max.max(p[i] * (m - rank) as f64);
        adjusted[i] = running_max.min(1.0);
    }
    adjusted
}

/// Benjamini–Hochberg adjusted p-values (q-values), in the order given.
///
/// As statsmodels' `multipletests(p, method='fdr_bh')`: the i-th smallest
/// of m p-values (from 1) is divided by i/m, then made non-decreasing by
/// taking the minimum over it and every larger p, and capped at 1.
pub fn benjamini_hochberg(p: &[f64]) -> Vec<f64> {
    let (mut adjusted, order) = family(p);
    let m = order.len() as f64;
    let mut running_min = f64::INFINITY;
    for (rank, &i) in order.iter().enumerate().rev() {
        running_min = running_min.min(p[i] / ((rank + 1) as f64 / m));
        adjusted[i] = running_min.min(1.0);
    }
    adjusted
}

/// All-NaN adjusted values to fill in, and the indices of the family (the
/// p-values that are not NaN) from the smallest p to the largest.
fn family(p: &[f64]) -> (Vec<f64>, Vec<usize>) {
    let mut order: Vec<usize> = (0..p.len()).filter(|&i| !p[i].is_nan()).collect();
    order.sort_by(|&i, &j| p[i].total_cmp(&p[j]));
    (vec![f64::NAN; p.len()], order)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each value is within 1e-12 of the expected one, NaN where expected.
    fn close_all(got: &[f64], expected: &[f64]) {
        assert_eq!(got.len(), expected.len());
        for (&x, &y) in got.iter().zip(expected) {
            assert!(
                x.is_nan() && y.is_nan() || (x - y).abs() < 1e-12,
                "{got:?} != {expected:?}"
            );
        }
    }

    /// statsmodels counts a NaN in the family (Holm) or returns all NaN
    /// (BH), so the references are statsmodels 0.15 on the family without
    /// the NaN, with the NaN put back in its place:
    /// `multipletests([0.01, 0.04, 0.03, 0.005, 0.20, 0.04], method='holm')[1]`
    /// = [0.05, 0.12, 0.12, 0.03, 0.2, 0.12], and with method='fdr_bh'
    /// = [0.030000000000000002, 0.048, 0.048, 0.030000000000000002, 0.2, 0.048].
    const P: [f64; 7] = [0.01, 0.04, f64::NAN, 0.03, 0.005, 0.20, 0.04];

    #[test]
    fn holm_matches_statsmodels_and_skips_nan() {
        close_all(&holm(&P), &[0.05, 0.12, f64::NAN, 0.12, 0.03, 0.2, 0.12]);
    }

    #[test]
    fn benjamini_hochberg_matches_statsmodels_and_skips_nan() {
        close_all(
            &benjamini_hochberg(&P),
            &[
                0.030000000000000002,
                0.048,
                f64::NAN,
                0.048,
                0.030000000000000002,
                0.2,
                0.048,
            ],
        );
    }

    /// `multipletests([0.5, 0.6, 0.9, 0.8], method=m)[1]`: all 1.0 ('holm'),
    /// all 0.9 ('fdr_bh').
    #[test]
    fn adjusted_values_are_capped_and_monotone() {
        let p = [0.5, 0.6, 0.9, 0.8];
        close_all(&holm(&p), &[1.0; 4]);
        close_all(&benjamini_hochberg(&p), &[0.9; 4]);
        assert!(holm(&[]).is_empty() && benjamini_hochberg(&[f64::NAN])[0].is_nan());
    }
}
