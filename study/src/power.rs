//! Power of the source's test, analytically: the one-tailed pooled
//! two-sample t-test under a true standardised difference d has a
//! noncentral t distribution with df = n_A + n_B − 2 and noncentrality
//! d·sqrt(n_A·n_B / (n_A + n_B)). Also the confidence interval of d (by
//! inverting that distribution) and the binomial interval of a simulated
//! power.

use statrs::distribution::{Beta, Continuous, ContinuousCDF, StudentsT};
use statrs::function::beta::beta_reg;
use statrs::function::gamma::{gamma_ur, ln_gamma};

/// Φ, the standard normal CDF, as Q(½, x²/2): statrs 0.19's `erfc` is off
/// by ~5e-12 at Φ(−1.2) (apparently as its rational approximations' offsets
/// are Boost's decimal literals, not Boost's float-rounded constants); its
/// incomplete gamma is good to ~1e-16.
pub(crate) fn standard_normal_cdf(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    if x == 0.0 {
        return 0.5;
    }
    if x.is_infinite() {
        return if x > 0.0 { 1.0 } else { 0.0 };
    }
    let upper_tail = 0.5 * gamma_ur(0.5, x * x / 2.0);
    if x < 0.0 { upper_tail } else { 1.0 - upper_tail }
}

/// Student's t quantile: statrs' (AS 109 on the incomplete beta) is good
/// to ~1e-12; two Newton steps on its (accurate) CDF take it to ~1e-15.
fn student_t_quantile(probability: f64, df: f64) -> f64 {
    let dist = StudentsT::new(0.0, 1.0, df).expect("df > 0");
    let mut t = dist.inverse_cdf(probability);
    for _ in 0..2 {
        let density = dist.pdf(t);
        if density > 0.0 {
            t -= (dist.cdf(t) - probability) / density;
        }
    }
    t
}

/// The CDF of the noncentral t distribution at `t`.
///
/// For t ≥ 0 it is the Poisson mixture (Lenth 1989, AS 243)
/// Φ(−δ) + ½ Σᵢ [Pᵢ·I_x(i + ½, df/2) + Qᵢ·I_x(i + 1, df/2)], x = t²/(t² + df),
/// Pᵢ = e^{−δ²/2} (δ²/2)ⁱ / i!, Qᵢ = e^{−δ²/2} (δ²/2)ⁱ δ / (√2·Γ(i + 3/2)).
/// As Benton & Krishnamoorthy (2003) do, the sum starts at the largest
/// Poisson weight (i = ⌊δ²/2⌋) and runs both ways, so a large δ neither
/// underflows the first weight nor needs thousands of terms; the incomplete
/// betas follow by their recurrences in i. For t < 0,
/// F(t; df, δ) = 1 − F(−t; df, −δ). δ = 0 is Student's t.
pub fn noncentral_t_cdf(t: f64, df: f64, noncentrality: f64) -> f64 {
    if t.is_nan() || df.is_nan() || noncentrality.is_nan() || df <= 0.0 {
        return f64::NAN;
    }
    if t < 0.0 {
        1.0 - cdf_at_nonnegative_t(-t, df, -noncentrality)
    } else {
        cdf_at_nonnegative_t(t, df, noncentrality)
    }
}

/// The neglected rest of the sum is kept below this, which is below what a
/// double resolves in a probability.
const NCT_TOLERANCE: f64 = 1e-17;
/// Far more terms than any |δ| below ~10³ needs (about 10·|δ| + 100).
const NCT_MAX_TERMS: usize = 20_000;

fn cdf_at_nonnegative_t(t: f64, df: f64, delta: f64) -> f64 {
    let lower_normal = standard_normal_cdf(-delta);
    let t_squared = t * t;
    if t_squared.is_infinite() {
        return 1.0;
    }
    if t_squared == 0.0 {
        return lower_normal;
    }
    let x = t_squared / (t_squared + df);
    // 1 − x without the cancellation when t² ≫ df.
    let y = df / (t_squared + df);
    let b = df / 2.0;
    let lambda = delta * delta / 2.0;
    let mode = lambda.floor();
    // ln of e^{−λ} λ^k, with 0·ln 0 = 0 when δ = 0.
    let ln_poisson_numerator = -lambda + if mode > 0.0 { mode * lambda.ln() } else { 0.0 };
    let p_mode = (ln_poisson_numerator - ln_gamma(mode + 1.0)).exp();
    let q_mode = delta / std::f64::consts::SQRT_2 * (ln_poisson_numerator - ln_gamma(mode + 1.5)).exp();
    // I_x(a, b) for a = k + ½ (with P) and a = k + 1 (with Q), and the steps
    // s(a) = I_x(a, b) − I_x(a + 1, b) = x^a y^b Γ(a + b) / (Γ(a + 1) Γ(b)).
    let step = |a: f64| (a * x.ln() + b * y.ln() + ln_gamma(a + b) - ln_gamma(a + 1.0) - ln_gamma(b)).exp();
    let (a_p, a_q) = (mode + 0.5, mode + 1.0);
    let (beta_p, beta_q) = (beta_reg(a_p, b, x), beta_reg(a_q, b, x));
    let (step_p, step_q) = (step(a_p), step(a_q));
    let mut sum = p_mode * beta_p + q_mode * beta_q;
    let mut poisson_mass = p_mode;

    // Downwards to i = 0: I_x(a − 1, b) = I_x(a, b) + s(a − 1), with
    // s(a − 1) = s(a)·a / (x (a + b − 1)). Weights fall away from the mode.
    let (mut p, mut q, mut bp, mut bq, mut sp, mut sq) = (p_mode, q_mode, beta_p, beta_q, step_p, step_q);
    let mut i = mode;
    while i > 0.0 {
        let (ap, aq) = (i + 0.5, i + 1.0);
        sp *= ap / (x * (ap + b - 1.0));
        sq *= aq / (x * (aq + b - 1.0));
        bp += sp;
        bq += sq;
        p *= i / lambda;
        q *= (i + 0.5) / lambda;
        i -= 1.0;
        sum += p * bp + q * bq;
        poisson_mass += p;
        // The weights fall at least geometrically from here down.
        if p + q.abs() < NCT_TOLERANCE {
            break;
        }
    }

    // Upwards: I_x(a + 1, b) = I_x(a, b) − s(a), s(a + 1) = s(a)·x (a + b)/(a + 1).
    // Beyond the mode |Qᵢ| ≤ Pᵢ and I_x falls, so the rest of the sum is at
    // most 2·(the Poisson tail beyond i)·I_x(i + ½); the tail is at most
    // 1 − Σ Pⱼ so far, and at most Pᵢ·r/(1 − r), r = λ/(i + 1), once r < 1
    // (the bound that still falls once 1 − Σ Pⱼ is down to rounding).
    let (mut p, mut q, mut bp, mut bq, mut sp, mut sq) = (p_mode, q_mode, beta_p, beta_q, step_p, step_q);
    let mut i = mode;
    for _ in 0..NCT_MAX_TERMS {
        let (ap, aq) = (i + 0.5, i + 1.0);
        bp = (bp - sp).max(0.0);
        bq = (bq - sq).max(0.0);
        sp *= x * (ap + b) / (ap + 1.0);
        sq *= x * (aq + b) / (aq + 1.0);
        i += 1.0;
        p *= lambda / i;
        q *= lambda / (i + 0.5);
        sum += p * bp + q * bq;
        poisson_mass += p;
        let ratio = lambda / (i + 1.0);
        let geometric_tail = if ratio < 1.0 {
            p * ratio / (1.0 - ratio)
        } else {
            f64::INFINITY
        };
        let poisson_tail = (1.0 - poisson_mass).max(0.0).min(geometric_tail);
        if 2.0 * poisson_tail * bp < NCT_TOLERANCE {
            break;
        }
    }
    (lower_normal + 0.5 * sum).clamp(0.0, 1.0)
}

/// The power of the one-tailed pooled t-test at level `alpha` when the
/// true effect is `d` standard deviations in the hypothesis' direction
/// (d > 0 is an effect the test looks for).
pub fn analytic_power(d: f64, n_a: u32, n_b: u32, alpha: f64) -> f64 {
    let (na, nb) = (f64::from(n_a), f64::from(n_b));
    let df = na + nb - 2.0;
    if df <= 0.0 || !(alpha > 0.0 && alpha < 1.0) {
        return f64::NAN;
    }
    let critical = student_t_quantile(1.0 - alpha, df);
    let noncentrality = d * (na * nb / (na + nb)).sqrt();
    1.0 - noncentral_t_cdf(critical, df, noncentrality)
}

/// The smallest n per group (equal groups, n ≥ 2) whose analytic power
/// reaches `target`, searching up to `max_n`; `None` if none does.
///
/// Power rises with n when d > 0, so this bisects; for d ≤ 0 the power
/// never exceeds alpha and there is no such n.
pub fn smallest_n(d: f64, alpha: f64, target: f64, max_n: u32) -> Option<u32> {
    let reaches = |n: u32| analytic_power(d, n, n, alpha) >= target;
    if d.is_nan() || d <= 0.0 || max_n < 2 || !reaches(max_n) {
        return None;
    }
    // reaches(high) always; reaches(low) never (low = 1 is not a size).
    let (mut low, mut high) = (1, max_n);
    while high - low > 1 {
        let middle = low + (high - low) / 2;
        if reaches(middle) {
            high = middle;
        } else {
            low = middle;
        }
    }
    Some(high)
}

/// Cohen's d implied by a pooled two-sample t: d = t·sqrt(1/n_A + 1/n_B).
pub fn d_from_t(t: f64, n_a: f64, n_b: f64) -> f64 {
    t * (1.0 / n_a + 1.0 / n_b).sqrt()
}

/// The two-sided `level` (say 0.95) confidence interval of Cohen's d, from
/// the noncentral t distribution of the pooled t.
///
/// Steiger & Fouladi's inversion (as MBESS's `ci.smd`): with the observed
/// t = d / sqrt(1/n_A + 1/n_B), the lower noncentrality puts t at the
/// upper (1 + level)/2 quantile, the upper at the lower (1 − level)/2 one;
/// both convert back to d. NaN for non-finite d or fewer than 3 values.
pub fn d_interval(d: f64, n_a: usize, n_b: usize, level: f64) -> (f64, f64) {
    let none = (f64::NAN, f64::NAN);
    if !d.is_finite() || n_a == 0 || n_b == 0 || n_a + n_b < 3 || !(level > 0.0 && level < 1.0) {
        return none;
    }
    let (na, nb) = (n_a as f64, n_b as f64);
    let df = na + nb - 2.0;
    let scale = (1.0 / na + 1.0 / nb).sqrt();
    let t = d / scale;
    let tail = (1.0 - level) / 2.0;
    // The CDF at the observed t falls as the noncentrality rises.
    let cdf_minus = |target: f64| move |delta: f64| noncentral_t_cdf(t, df, delta) - target;
    match (
        falling_root(cdf_minus(1.0 - tail), t),
        falling_root(cdf_minus(tail), t),
    ) {
        (Some(low), Some(high)) => (low * scale, high * scale),
        _ => none,
    }
}

/// The root of a falling function near `guess`: a bracket grown by
/// doubling steps, then Brent's method.
fn falling_root(f: impl Fn(f64) -> f64, guess: f64) -> Option<f64> {
    let (mut low, mut high) = (guess - 1.0, guess + 1.0);
    let mut step = 2.0;
    for _ in 0..64 {
        let (f_low, f_high) = (f(low), f(high));
        if f_low >= 0.0 && f_high <= 0.0 {
            return brent(&f, low, high, f_low, f_high);
        }
        if f_low < 0.0 {
            low -= step;
        }
        if f_high > 0.0 {
            high += step;
        }
        step *= 2.0;
    }
    None
}

/// Brent's method (as SciPy's `brentq`) on a bracket whose ends have
/// values of opposite signs, to a few ulps.
fn brent(f: &impl Fn(f64) -> f64, a: f64, b: f64, fa: f64, fb: f64) -> Option<f64> {
    const ABSOLUTE_TOLERANCE: f64 = 1e-14;
    let (mut previous, mut current, mut f_previous, mut f_current) = (a, b, fa, fb);
    let (mut contra, mut f_contra) = (0.0, 0.0);
    let (mut step, mut last_step) = (0.0f64, 0.0f64);
    if f_previous == 0.0 {
        return Some(previous);
    }
    if f_current == 0.0 {
        return Some(current);
    }
    for _ in 0..200 {
        if f_previous != 0.0 && f_current != 0.0 && (f_previous < 0.0) != (f_current < 0.0) {
            contra = previous;
            f_contra = f_previous;
            step = current - previous;
            last_step = step;
        }
        if f_contra.abs() < f_current.abs() {
            previous = current;
            current = contra;
            contra = previous;
            f_previous = f_current;
            f_current = f_contra;
            f_contra = f_previous;
        }
        let tolerance = (ABSOLUTE_TOLERANCE + 4.0 * f64::EPSILON * current.abs()) / 2.0;
        let bisect = (contra - current) / 2.0;
        if f_current == 0.0 || bisect.abs() < tolerance {
            return Some(current);
        }
        if last_step.abs() > tolerance && f_current.abs() < f_previous.abs() {
            let proposal = if previous == contra {
                // Secant.
                -f_current * (current - previous) / (f_current - f_previous)
            } else {
                // Inverse quadratic interpolation.
                let d_previous = (f_previous - f_current) / (previous - current);
                let d_contra = (f_contra - f_current) / (contra - current);
                -f_current * (f_contra * d_contra - f_previous * d_previous)
                    / (d_contra * d_previous * (f_contra - f_previous))
            };
            if 2.0 * proposal.abs() < last_step.abs().min(3.0 * bisect.abs() - tolerance) {
                last_step = step;
                step = proposal;
            } else {
                step = bisect;
                last_step = bisect;
            }
        } else {
            step = bisect;
            last_step = bisect;
        }
        previous = current;
        f_previous = f_current;
        current += if step.abs() > tolerance {
            step
        } else {
            tolerance.copysign(bisect)
        };
        f_current = f(current);
    }
    None
}

/// The exact (Clopper–Pearson) two-sided `level` interval of a proportion
/// `successes / trials`.
///
/// The bounds are Beta quantiles: Beta(k, n − k + 1) at (1 − level)/2 and
/// Beta(k + 1, n − k) at (1 + level)/2, 0 and 1 at k = 0 and k = n.
/// (0, 1) without trials; NaN if successes exceed trials.
pub fn binomial_interval(successes: u64, trials: u64, level: f64) -> (f64, f64) {
    if successes > trials || !(level > 0.0 && level < 1.0) {
        return (f64::NAN, f64::NAN);
    }
    let (k, n) = (successes as f64, trials as f64);
    let tail = (1.0 - level) / 2.0;
    let quantile = |a: f64, b: f64, p: f64| Beta::new(a, b).expect("shapes > 0").inverse_cdf(p);
    let low = if successes == 0 {
        0.0
    } else {
        quantile(k, n - k + 1.0, tail)
    };
    let high = if successes == trials {
        1.0
    } else {
        quantile(k + 1.0, n - k, 1.0 - tail)
    };
    (low, high)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(x: f64, y: f64, tolerance: f64) {
        assert!(
            (x - y).abs() < tolerance,
            "{x} != {y} (off by {:e})",
            (x - y).abs()
        );
    }

    /// (t, df, δ, `scipy.stats.nct.cdf(t, df, δ)`), SciPy 1.17.1; at δ = 0
    /// `stats.t.cdf(t, df)` gives the same values.
    const NCT_CDF: [(f64, f64, f64, f64); 18] = [
        (1.5, 10.0, 1.0, 0.6695168482153548),
        (2.0, 30.0, 2.5, 0.3083344536475149),
        (-1.0, 8.0, 0.5, 0.07672309311130024),
        (-0.5, 20.0, -1.5, 0.8420981798061749),
        (0.7, 5.0, -2.0, 0.9954666619422031),
        (3.0, 2.0, 0.0, 0.9522670168666454),
        (-1.3, 17.0, 0.0, 0.10547590694376348),
        (12.0, 100.0, 12.0, 0.4896040217814702),
        (8.0, 198.0, 10.0, 0.031152802174139037),
        (-2.0, 3.0, -3.0, 0.8203298982343324),
        (0.0, 15.0, 1.2, 0.11506967022170833),
        (1.0, 200.0, -12.0, 1.0),
        (15.0, 4.0, 11.0, 0.7052641406190163),
        (-9.0, 60.0, -11.5, 0.9744899244669972),
        (30.0, 150.0, 25.0, 0.9939736345334497),
        // Far beyond |δ| = 12 (a large d's interval from big groups).
        (30.0, 398.0, 33.0, 0.019646148736280226),
        (30.0, 398.0, 27.0, 0.9798200009393964),
        (45.0, 20.0, 40.0, 0.7268913250442259),
    ];

    #[test]
    fn noncentral_t_cdf_matches_scipy() {
        for (t, df, delta, expected) in NCT_CDF {
            close(noncentral_t_cdf(t, df, delta), expected, 1e-12);
        }
    }

    #[test]
    fn noncentral_t_cdf_reflects_and_handles_the_edges() {
        for (t, df, delta) in [(1.7, 9.0, 0.8), (0.4, 40.0, -3.0), (6.0, 3.0, 5.0)] {
            close(
                noncentral_t_cdf(-t, df, -delta),
                1.0 - noncentral_t_cdf(t, df, delta),
                1e-15,
            );
        }
        let student = StudentsT::new(0.0, 1.0, 7.0).unwrap();
        close(noncentral_t_cdf(-0.9, 7.0, 0.0), student.cdf(-0.9), 1e-14);
        assert_eq!(noncentral_t_cdf(f64::INFINITY, 5.0, 2.0), 1.0);
        assert_eq!(noncentral_t_cdf(f64::NEG_INFINITY, 5.0, 2.0), 0.0);
        assert!(noncentral_t_cdf(1.0, 0.0, 2.0).is_nan());
    }

    /// `1 - stats.nct.cdf(stats.t.ppf(1 - alpha, 2*n - 2), 2*n - 2, d*np.sqrt(n/2))`
    /// for (d, n, alpha), SciPy 1.17.1; with unequal groups n_A = 12,
    /// n_B = 20: `1 - stats.nct.cdf(stats.t.ppf(0.95, 30), 30, 0.6*np.sqrt(12*20/32))`.
    #[test]
    fn analytic_power_matches_scipy() {
        for (d, n, alpha, expected) in [
            (0.5, 20, 0.05, 0.46337434929640897),
            (0.8, 10, 0.05, 0.5303874685238489),
            (0.3, 100, 0.01, 0.41312315917638953),
            (1.2, 5, 0.1, 0.6967568472730515),
            (0.0, 30, 0.05, 0.050000000000000044),
            (-0.4, 25, 0.05, 0.0011851222629241098),
        ] {
            close(analytic_power(d, n, n, alpha), expected, 1e-12);
        }
        close(analytic_power(0.6, 12, 20, 0.05), 0.484493599588811, 1e-12);
        assert!(analytic_power(0.5, 1, 1, 0.05).is_nan());
    }

    /// The same SciPy power at n = 50 is 0.7989361641501764 and at n = 51
    /// 0.8058985990939889, so 51 per group is the smallest reaching 0.8.
    #[test]
    fn smallest_n_finds_51_per_group_for_a_medium_effect() {
        assert_eq!(smallest_n(0.5, 0.05, 0.8, 1000), Some(51));
        assert_eq!(smallest_n(0.5, 0.05, 0.8, 51), Some(51));
        assert_eq!(smallest_n(0.5, 0.05, 0.8, 50), None);
        assert_eq!(smallest_n(3.0, 0.05, 0.5, 100), Some(2));
        assert_eq!(smallest_n(0.0, 0.05, 0.8, 1000), None);
        assert_eq!(smallest_n(-0.5, 0.05, 0.8, 1000), None);
    }

    /// For (d, n_A, n_B, level), with df = n_A + n_B - 2,
    /// s = np.sqrt(1/n_A + 1/n_B), t = d/s, tail = (1 - level)/2:
    /// `s * optimize.brentq(lambda x: stats.nct.cdf(t, df, x) - (1 - tail), t - 6, t + 6, xtol=1e-14)`
    /// for the low end and the same with `- tail` for the high end (SciPy 1.17.1).
    #[test]
    fn d_interval_matches_inverting_scipys_noncentral_t() {
        for (d, n_a, n_b, level, low, high) in [
            (
                -1.6697463912549548,
                7,
                6,
                0.95,
                -2.9330238101492463,
                -0.35303678601002086,
            ),
            (0.5, 20, 20, 0.95, -0.13301811322887516, 1.1266612752942882),
            (1.2, 10, 15, 0.90, 0.4570033026809528, 1.9194362957940034),
            (0.0, 30, 30, 0.95, -0.5060605247526639, 0.5060605247526639),
            (2.5, 40, 35, 0.99, 1.6996819138018677, 3.297576665503483),
        ] {
            // A CDF ~1e-14 off moves a root in a thin (99%) tail by ~1e-12.
            let (got_low, got_high) = d_interval(d, n_a, n_b, level);
            close(got_low, low, 1e-11);
            close(got_high, high, 1e-11);
        }
        assert!(d_interval(f64::NAN, 5, 5, 0.95).0.is_nan());
        assert!(d_interval(1.0, 1, 1, 0.95).1.is_nan());
    }

    /// `ci = stats.binomtest(k, n).proportion_ci(0.95, method='exact')`,
    /// (ci.low, ci.high), SciPy 1.17.1 (which finds them with brentq, to ~1e-12).
    #[test]
    fn binomial_interval_matches_scipy() {
        for (k, n, low, high) in [
            (0, 20, 0.0, 0.16843347098308548),
            (7, 20, 0.1539092047845412, 0.5921885345328283),
            (20, 20, 0.8315665290169145, 1.0),
            (512, 1000, 0.48052265925030013, 0.5434065053511318),
            (1, 3, 0.008403758659612647, 0.9057006759492866),
        ] {
            let (got_low, got_high) = binomial_interval(k, n, 0.95);
            close(got_low, low, 1e-11);
            close(got_high, high, 1e-11);
        }
        assert_eq!(binomial_interval(0, 0, 0.95), (0.0, 1.0));
        assert!(binomial_interval(3, 2, 0.95).0.is_nan());
    }
}
