//! Comparisons of two groups (`docs/kitchen-spec.md` section 4): the one-tailed
//! pooled-variance t-test the source reports, Welch's test beside it,
//! Cohen's d and a 95% confidence interval of the difference. The t
//! distribution comes from `statrs`.

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};

/// The direction of a one-tailed hypothesis about group B against group A.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Hypothesis {
    /// B's mean is below A's (say, fewer failures with guidance).
    Less,
    /// B's mean is above A's.
    Greater,
}

impl Hypothesis {
    pub fn symbol(self) -> &'static str {
        match self {
            Hypothesis::Less => "<",
            Hypothesis::Greater => ">",
        }
    }
}

/// Mean, standard deviation and size of one group.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub n: usize,
    pub mean: f64,
    /// Sample standard deviation (n - 1); `None` for fewer than two values.
    pub sd: Option<f64>,
}

impl Summary {
    pub fn of(values: &[f64]) -> Option<Summary> {
        let n = values.len();
        if n == 0 {
            return None;
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let sd = (n > 1).then(|| variance(values, mean).sqrt());
        Some(Summary { n, mean, sd })
    }

    /// Standard error of the mean.
    pub fn se(&self) -> Option<f64> {
        self.sd.map(|sd| sd / (self.n as f64).sqrt())
    }
}

fn variance(values: &[f64], mean: f64) -> f64 {
    values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (values.len() as f64 - 1.0)
}

/// B against A for one measure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    pub a: Summary,
    pub b: Summary,
    pub hypothesis: Hypothesis,
    /// (mean B - mean A) / mean A, in percent; `None` when mean A is 0.
    pub pct_change: Option<f64>,
    /// Pooled-variance t of B - A.
    pub t: f64,
    pub df: f64,
    /// One-tailed p of the pooled test in the hypothesis' direction.
    pub p: f64,
    pub welch_t: f64,
    pub welch_df: f64,
    pub welch_p: f64,
    /// Cohen's d of B - A, with the pooled standard deviation.
    pub cohens_d: f64,
    /// 95% confidence interval of mean B - mean A (pooled).
    pub ci_low: f64,
    pub ci_high: f64,
    /// 95% confidence interval of Cohen's d, by inverting the noncentral t
    /// of the pooled t (`power::d_interval`): a d from small groups is
    /// uncertain far beyond what its point value suggests.
    pub d_ci_low: f64,
    pub d_ci_high: f64,
}

fn one_tailed(t: f64, df: f64, hypothesis: Hypothesis) -> f64 {
    if t.is_nan() || df.is_nan() || df <= 0.0 {
        return f64::NAN;
    }
    let dist = StudentsT::new(0.0, 1.0, df).expect("df > 0");
    match hypothesis {
        Hypothesis::Less => dist.cdf(t),
        Hypothesis::Greater => dist.sf(t),
    }
}

/// Compares two groups; `None` unless each has at least two values.
pub fn compare(a: &[f64], b: &[f64], hypothesis: Hypothesis) -> Option<Comparison> {
    let (sa, sb) = (Summary::of(a)?, Summary::of(b)?);
    let (va, vb) = (sa.sd? * sa.sd?, sb.sd? * sb.sd?);
    let (na, nb) = (sa.n as f64, sb.n as f64);
    let diff = sb.mean - sa.mean;

    let df = na + nb - 2.0;
    let pooled_var = ((na - 1.0) * va + (nb - 1.0) * vb) / df;
    let se = (pooled_var * (1.0 / na + 1.0 / nb)).sqrt();
    let t = diff / se;
    let p = one_tailed(t, df, hypothesis);
    let critical = StudentsT::new(0.0, 1.0, df).expect("df > 0").inverse_cdf(0.975);

    let (wa, wb) = (va / na, vb / nb);
    let welch_se = (wa + wb).sqrt();
    let welch_t = diff / welch_se;
    let welch_df = (wa + wb).powi(2) / (wa * wa / (na - 1.0) + wb * wb / (nb - 1.0));
    let welch_p = one_tailed(welch_t, welch_df, hypothesis);
    let cohens_d = diff / pooled_var.sqrt();
    let (d_ci_low, d_ci_high) = crate::power::d_interval(cohens_d, sa.n, sb.n, 0.95);

    Some(Comparison {
        a: sa,
        b: sb,
        hypothesis,
        pct_change: (sa.mean != 0.0).then(|| 100.0 * diff / sa.mean),
        t,
        df,
        p,
        welch_t,
        welch_df,
        welch_p,
        cohens_d,
        ci_low: diff - critical * se,
        ci_high: diff + critical * se,
        d_ci_low,
        d_ci_high,
    })
}

/// Two measurements of the same participants (say, object rewards in the
/// first and the last quarter of training): a one-tailed paired t-test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairedComparison {
    pub n: usize,
    pub mean_first: f64,
    pub mean_second: f64,
    /// Mean of second - first.
    pub mean_difference: f64,
    pub hypothesis: Hypothesis,
    pub t: f64,
    pub df: f64,
    pub p: f64,
    /// Cohen's d_z: mean difference over the standard deviation of the differences.
    pub cohens_dz: f64,
    pub ci_low: f64,
    pub ci_high: f64,
}

/// Compares paired values (`second` against `first`); `None` for fewer than two pairs.
pub fn paired(first: &[f64], second: &[f64], hypothesis: Hypothesis) -> Option<PairedComparison> {
    assert_eq!(first.len(), second.len(), "paired values come in pairs");
    let differences: Vec<f64> = first.iter().zip(second).map(|(a, b)| b - a).collect();
    let d = Summary::of(&differences)?;
    let sd = d.sd?;
    let df = d.n as f64 - 1.0;
    let se = sd / (d.n as f64).sqrt();
    let t = d.mean / se;
    let critical = StudentsT::new(0.0, 1.0, df).expect("df > 0").inverse_cdf(0.975);
    Some(PairedComparison {
        n: d.n,
        mean_first: Summary::of(first)?.mean,
        mean_second: Summary::of(second)?.mean,
        mean_difference: d.mean,
        hypothesis,
        t,
        df,
        p: one_tailed(t, df, hypothesis),
        cohens_dz: d.mean / sd,
        ci_low: d.mean - critical * se,
        ci_high: d.mean + critical * se,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: [f64; 7] = [12.0, 15.0, 11.0, 18.0, 14.0, 16.0, 13.0];
    const B: [f64; 6] = [9.0, 11.0, 8.0, 12.0, 10.0, 13.0];

    fn close(x: f64, y: f64) {
        assert!((x - y).abs() < 1e-9, "{x} != {y}");
    }

    /// Each value of `got` is close to the one at its place in `expected`.
    fn close_all(got: &[f64], expected: &[f64]) {
        assert_eq!(got.len(), expected.len());
        for (&x, &y) in got.iter().zip(expected) {
            assert!((x - y).abs() < 1e-9, "{got:?} != {expected:?}");
        }
    }

    /// Expected values computed with SciPy 1.x:
    /// `stats.ttest_ind(B, A, alternative='less')` (pooled and `equal_var=False`),
    /// `stats.ttest_ind(B, A).confidence_interval(0.95)`, and d by hand with numpy.
    #[test]
    fn the_tests_match_scipy_on_a_worked_example() {
        let c = compare(&A, &B, Hypothesis::Less).unwrap();
        // The pooled test, Welch's, then the interval and d.
        close_all(
            &[c.t, c.df, c.p],
            &[-3.0012590494731177, 11.0, 0.006026343477391569],
        );
        close_all(
            &[c.welch_t, c.welch_df, c.welch_p],
            &[-3.0642930174431586, 10.92306078094963, 0.005425503131760445],
        );
        close_all(
            &[c.ci_low, c.ci_high, c.cohens_d],
            &[-6.314360795022711, -0.9713534906915737, -1.6697463912549548],
        );
        let greater = compare(&A, &B, Hypothesis::Greater).unwrap();
        close(greater.p, 0.9939736565226084);
    }

    /// The interval of d inverts `scipy.stats.nct.cdf` at the pooled t
    /// (SciPy 1.17.1, df = 11, s = sqrt(1/7 + 1/6), t = d / s):
    /// `s * brentq(lambda x: nct.cdf(t, 11, x) - 0.975, t - 6, t + 6, xtol=1e-14)`
    /// and the same at 0.025.
    #[test]
    fn the_interval_of_d_inverts_the_noncentral_t() {
        let c = compare(&A, &B, Hypothesis::Less).unwrap();
        close_all(
            &[c.d_ci_low, c.d_ci_high],
            &[-2.9330238101492463, -0.35303678601002086],
        );
    }

    #[test]
    fn a_group_of_one_cannot_be_compared() {
        assert!(compare(&A, &[3.0], Hypothesis::Less).is_none());
    }

    #[test]
    fn percent_change_is_relative_to_group_a() {
        let c = compare(&[10.0, 10.0, 10.0, 10.5], &[5.0, 5.5, 5.0, 5.0], Hypothesis::Less).unwrap();
        let expected = 100.0 * (5.125 - 10.125) / 10.125;
        close(c.pct_change.unwrap(), expected);
    }

    /// Expected values computed with SciPy 1.x:
    /// `stats.ttest_rel(last, first, alternative='less')` and its
    /// `confidence_interval(0.95)`; d_z with numpy.
    #[test]
    fn the_paired_test_matches_scipy_on_a_worked_example() {
        let first = [5.0, 3.0, 6.0, 2.0, 4.0, 7.0, 3.0];
        let last = [2.0, 1.0, 4.0, 2.0, 1.0, 3.0, 0.0];
        let c = paired(&first, &last, Hypothesis::Less).unwrap();
        close_all(
            &[c.t, c.df, c.p],
            &[-5.049752469181038, 6.0, 0.0011671021519820165],
        );
        close_all(
            &[c.mean_difference, c.cohens_dz],
            &[-2.4285714285714284, -1.9086270308410551],
        );
        close_all(
            &[c.ci_low, c.ci_high],
            &[-3.6053618249702573, -1.2517810321725995],
        );
    }
}
