//! Tests that do not assume normal data, beside the source's t-test: the
//! counts the source compares (trials, actions, failures) are skewed and
//! capped. Mann–Whitney U (exact for small groups without ties) and a
//! permutation test of the difference of means.

use rand::SeedableRng;
use rand::distr::uniform::{SampleUniform, UniformSampler};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::power::standard_normal_cdf;
use crate::stats::Hypothesis;

/// Mann–Whitney U of group B against group A.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RankTest {
    /// U of group B: the number of pairs (a, b) with b > a, ties counting half.
    pub u: f64,
    /// One-tailed p in the hypothesis' direction.
    pub p: f64,
    /// Whether p is exact (the distribution of U enumerated) or from the
    /// normal approximation with tie and continuity corrections.
    pub exact: bool,
}

/// SciPy's `method='auto'` rule: the exact distribution when one group has
/// at most this many values and there are no ties (the exact distribution
/// assumes distinct ranks), else the normal approximation.
pub const EXACT_MAX_SMALLER_GROUP: usize = 8;

/// U and its one-tailed p; `None` unless each group has a value (or if a
/// value is NaN, which has no rank).
///
/// Matches SciPy's `mannwhitneyu(x=b, y=a, alternative=..., method='auto')`
/// (`Less` is SciPy's `'less'`): the statistic is SciPy's U1 of `b`.
pub fn mann_whitney(a: &[f64], b: &[f64], hypothesis: Hypothesis) -> Option<RankTest> {
    if a.is_empty() || b.is_empty() || a.iter().chain(b).any(|v| v.is_nan()) {
        return None;
    }
    let (n_a, n_b) = (a.len(), b.len());
    let n = n_a + n_b;
    let mut pooled: Vec<(f64, bool)> = a
        .iter()
        .map(|&v| (v, false))
        .chain(b.iter().map(|&v| (v, true)))
        .collect();
    pooled.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));

    // Average ranks over runs of equal values; Σ(t³ − t) for the tie correction.
    let (mut rank_sum_b, mut tie_term) = (0.0, 0.0);
    let mut start = 0;
    while start < n {
        let end = start
            + pooled[start..]
                .iter()
                .take_while(|v| v.0 == pooled[start].0)
                .count();
        let average_rank = (start + 1 + end) as f64 / 2.0;
        let in_b = pooled[start..end].iter().filter(|v| v.1).count();
        rank_sum_b += average_rank * in_b as f64;
        let t = (end - start) as f64;
        tie_term += t * t * t - t;
        start = end;
    }
    let pairs = (n_a * n_b) as f64;
    let u = rank_sum_b - (n_b * (n_b + 1)) as f64 / 2.0;
    // Both tails as an upper tail: B < A is U of A large.
    let u_tail = match hypothesis {
        Hypothesis::Greater => u,
        Hypothesis::Less => pairs - u,
    };

    let exact_p = (n_a.min(n_b) <= EXACT_MAX_SMALLER_GROUP && tie_term == 0.0)
        .then(|| exact_upper_tail(n_a.min(n_b), n_a.max(n_b), u_tail.round() as usize))
        .flatten();
    let (p, exact) = match exact_p {
        Some(p) => (p, true),
        None => {
            let nf = n as f64;
            let sd = (pairs / 12.0 * ((nf + 1.0) - tie_term / (nf * (nf - 1.0)))).sqrt();
            let z = (u_tail - pairs / 2.0 - 0.5) / sd;
            (standard_normal_cdf(-z), false)
        }
    };
    Some(RankTest {
        u,
        p: p.clamp(0.0, 1.0),
        exact,
    })
}

/// P(U ≥ u) under the null for groups of `small` and `large` distinct
/// values, from exact integer counts; `None` if the number of splits does
/// not fit an i128 (only with a group of ~10⁵ values, where the normal
/// approximation is as good).
///
/// The counts of U are the coefficients of the Gaussian binomial
/// [small + large choose small]_q = Π_{i=1..small} (1 − q^{large+i}) / (1 − q^i),
/// built factor by factor, each step leaving the (nonnegative) counts of
/// [large + i choose i]_q. Only coefficients up to the smaller tail are
/// needed (U is symmetric about small·large / 2), so the polynomial is
/// truncated there.
fn exact_upper_tail(small: usize, large: usize, u: usize) -> Option<f64> {
    let pairs = small * large;
    if u == 0 {
        return Some(1.0);
    }
    if u > pairs {
        return Some(0.0);
    }
    let total = (1..=small).try_fold(1i128, |c, i| {
        Some(c.checked_mul((large + i) as i128)? / i as i128)
    })?;
    // P(U ≥ u) = P(U ≤ pairs − u) by symmetry, or 1 − P(U ≤ u − 1).
    let (lower_tail_to, complement) = if 2 * u > pairs {
        (pairs - u, false)
    } else {
        (u - 1, true)
    };
    let mut counts = vec![0i128; lower_tail_to + 1];
    counts[0] = 1;
    for i in 1..=small {
        let shift = large + i;
        for k in (shift..=lower_tail_to).rev() {
            counts[k] -= counts[k - shift];
        }
        for k in i..=lower_tail_to {
            counts[k] += counts[k - i];
        }
    }
    let lower: i128 = counts.iter().sum();
    let upper = if complement { total - lower } else { lower };
    Some(upper as f64 / total as f64)
}

/// A permutation test of mean B − mean A.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PermutationTest {
    /// One-tailed p in the hypothesis' direction.
    pub p: f64,
    /// Whether every split of the pooled values was enumerated.
    pub exact: bool,
    /// The number of splits p is computed from.
    pub resamples: u64,
}

/// Exact when the groups have at most `resamples` splits, else from
/// `resamples` random splits drawn from `seed` (then the observed split
/// counts once, so p is never 0). `None` unless each group has a value.
///
/// Matches SciPy's `permutation_test((b, a), mean difference,
/// permutation_type='independent', alternative=...)`: exact p is the share
/// of splits at least as extreme as the observed one (which is one of
/// them); the random p is (1 + count) / (resamples + 1). `resamples` in the
/// result is the number of splits enumerated, or of random ones drawn.
pub fn permutation(
    a: &[f64],
    b: &[f64],
    hypothesis: Hypothesis,
    resamples: u64,
    seed: u64,
) -> Option<PermutationTest> {
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let (n_a, n_b) = (a.len(), b.len());
    let pooled: Vec<f64> = a.iter().chain(b).copied().collect();
    // mean B − mean A = S_B·(1/n_A + 1/n_B) − total/n_A rises with the sum
    // S_B of group B's values, and falls with S_A. Splits are compared by
    // the sum of the smaller group, enumerated or drawn.
    let enumerate_b = n_b <= n_a;
    let size = n_a.min(n_b);
    let observed: f64 = if enumerate_b {
        pooled[n_a..].iter().sum()
    } else {
        pooled[..n_a].iter().sum()
    };
    let large_is_extreme = (hypothesis == Hypothesis::Greater) == enumerate_b;
    // Sums equal in exact arithmetic may differ by rounding (their terms are
    // added in another order). SciPy allows 100 ε of the observed statistic,
    // which vanishes when the observed difference is 0; 100 ε of Σ|x| bounds
    // the rounding of any sum of up to ~100 of the values.
    let tolerance = 100.0 * f64::EPSILON * pooled.iter().map(|v| v.abs()).sum::<f64>();
    let as_extreme = |sum: f64| {
        if large_is_extreme {
            sum >= observed - tolerance
        } else {
            sum <= observed + tolerance
        }
    };

    let splits = binomial_coefficient(n_a + n_b, size);
    if splits <= u128::from(resamples) {
        let count = count_subsets(&pooled, size, as_extreme);
        let splits = splits as u64;
        return Some(PermutationTest {
            p: count as f64 / splits as f64,
            exact: true,
            resamples: splits,
        });
    }

    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut shuffled = pooled;
    let n = shuffled.len();
    let mut count = 0u64;
    for _ in 0..resamples {
        // A partial Fisher–Yates shuffle: the first `size` places become a
        // uniformly random subset, whatever order the values were left in.
        // Each place's value is added as it is drawn, in the order (and
        // from the same zero) that `shuffled[..size].iter().sum()` adds them.
        let mut sum: f64 = std::iter::empty::<f64>().sum();
        for i in 0..size {
            // `rng.random_range(i..n)`, which calls this, inlined: half
            // the time of the test (the same draws, `random_splits_are_those_of_random_range`).
            let j = <usize as SampleUniform>::Sampler::sample_single(i, n, &mut rng).expect("i < n");
            shuffled.swap(i, j);
            sum += shuffled[i];
        }
        if as_extreme(sum) {
            count += 1;
        }
    }
    Some(PermutationTest {
        p: (1 + count) as f64 / (resamples as f64 + 1.0),
        exact: false,
        resamples,
    })
}

/// C(n, k), saturating at u128::MAX (beyond any number of resamples).
fn binomial_coefficient(n: usize, k: usize) -> u128 {
    let k = k.min(n - k);
    let mut c: u128 = 1;
    for i in 1..=k {
        // c·(n − k + i) / i is exact: c = C(n − k + i − 1, i − 1).
        match c.checked_mul((n - k + i) as u128) {
            Some(m) => c = m / i as u128,
            None => return u128::MAX,
        }
    }
    c
}

/// How many `size`-subsets of `values` have a sum `counts`, visiting them
/// in lexicographic order of indices and summing each left to right (so
/// the subset of the last `size` values sums as the observed group B does).
fn count_subsets(values: &[f64], size: usize, counts: impl Fn(f64) -> bool) -> u64 {
    let n = values.len();
    let mut chosen: Vec<usize> = (0..size).collect();
    // partial[j] is the sum of the values at chosen[..j].
    let mut partial = vec![0.0; size + 1];
    for j in 0..size {
        partial[j + 1] = partial[j] + values[chosen[j]];
    }
    let mut count = 0;
    loop {
        if counts(partial[size]) {
            count += 1;
        }
        // The next subset: advance the last index that can still move.
        let Some(j) = (0..size).rev().find(|&j| chosen[j] < n - size + j) else {
            return count;
        };
        chosen[j] += 1;
        for m in j + 1..size {
            chosen[m] = chosen[m - 1] + 1;
        }
        for m in j..size {
            partial[m + 1] = partial[m] + values[chosen[m]];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(x: f64, y: f64, tolerance: f64) {
        assert!((x - y).abs() < tolerance, "{x} != {y}");
    }

    /// `stats.mannwhitneyu(B, A, alternative=alt)` (SciPy 1.17.1, the
    /// default method='auto', which is exact here): statistic 3.0, and p
    /// 0.015151515151515152 ('less'), 0.9913419913419913 ('greater').
    #[test]
    fn mann_whitney_is_exact_for_small_groups_without_ties() {
        let a = [12.0, 15.0, 11.0, 18.0, 14.0];
        let b = [9.0, 11.5, 8.0, 13.0, 10.0, 7.0];
        let less = mann_whitney(&a, &b, Hypothesis::Less).unwrap();
        assert!(less.exact);
        close(less.u, 3.0, 1e-12);
        close(less.p, 0.015151515151515152, 1e-12);
        let greater = mann_whitney(&a, &b, Hypothesis::Greater).unwrap();
        assert!(greater.exact);
        close(greater.u, 3.0, 1e-12);
        close(greater.p, 0.9913419913419913, 1e-12);
    }

    /// SciPy is exact when either group has at most 8 values:
    /// `stats.mannwhitneyu(B, A, alternative=alt)` and the same with
    /// method='exact' both give U 8.0 and p 0.009696186166774402 ('less'),
    /// 0.9932126696832579 ('greater').
    #[test]
    fn mann_whitney_is_exact_when_one_group_is_small() {
        let a = [3.1, 4.7, 2.2, 5.9, 4.4];
        let b = [1.0, 2.5, 0.3, 3.3, 1.7, 2.9, 0.8, 4.0, 1.2, 2.0, 3.8, 0.5];
        let less = mann_whitney(&a, &b, Hypothesis::Less).unwrap();
        assert!(less.exact);
        close(less.u, 8.0, 1e-12);
        close(less.p, 0.009696186166774402, 1e-12);
        let greater = mann_whitney(&a, &b, Hypothesis::Greater).unwrap();
        close(greater.p, 0.9932126696832579, 1e-12);
    }

    /// Counts with ties: `stats.mannwhitneyu(B, A, alternative=alt)` (auto,
    /// hence asymptotic with tie and continuity corrections): U 18.5, p
    /// 0.000936374578619693 ('less'), 0.9992335387403347 ('greater').
    #[test]
    fn mann_whitney_uses_the_corrected_normal_approximation_with_ties() {
        let a = [3.0, 5.0, 2.0, 4.0, 4.0, 6.0, 3.0, 5.0, 7.0, 4.0, 2.0, 5.0];
        let b = [2.0, 1.0, 3.0, 2.0, 4.0, 1.0, 2.0, 3.0, 0.0, 2.0, 3.0, 1.0];
        let less = mann_whitney(&a, &b, Hypothesis::Less).unwrap();
        assert!(!less.exact);
        close(less.u, 18.5, 1e-12);
        close(less.p, 0.000936374578619693, 1e-12);
        let greater = mann_whitney(&a, &b, Hypothesis::Greater).unwrap();
        close(greater.p, 0.9992335387403347, 1e-12);
    }

    #[test]
    fn empty_or_nan_groups_have_no_test() {
        assert!(mann_whitney(&[], &[1.0], Hypothesis::Less).is_none());
        assert!(mann_whitney(&[1.0, f64::NAN], &[1.0], Hypothesis::Less).is_none());
        assert!(permutation(&[1.0], &[], Hypothesis::Less, 100, 1).is_none());
    }

    // The permutation references are all
    // `stats.permutation_test((B, A), diff, permutation_type='independent',
    // alternative=alt, n_resamples=10**6)` with
    // `def diff(x, y, axis): return np.mean(x, axis=axis) - np.mean(y, axis=axis)`,
    // which enumerates every split (SciPy 1.17.1).

    /// Non-integer values, 462 splits: p 0.05627705627705628 ('less'),
    /// 0.948051948051948 ('greater').
    #[test]
    fn permutation_is_exact_for_small_groups() {
        let a = [4.2, 5.1, 3.8, 6.0, 4.9];
        let b = [3.1, 4.0, 2.7, 4.4, 3.6, 5.2];
        let less = permutation(&a, &b, Hypothesis::Less, 10_000, 1).unwrap();
        assert_eq!((less.exact, less.resamples), (true, 462));
        close(less.p, 0.05627705627705628, 1e-12);
        let greater = permutation(&a, &b, Hypothesis::Greater, 10_000, 1).unwrap();
        close(greater.p, 0.948051948051948, 1e-12);
    }

    /// Integer counts, where many splits tie with the observed difference
    /// and must count as extreme: p 0.06277056277056277 ('less'),
    /// 0.9826839826839827 ('greater'). Group B is the larger here, so the
    /// other enumeration (of A's subsets) is the one exercised.
    #[test]
    fn permutation_counts_ties_with_the_observed_split() {
        let a = [3.0, 5.0, 2.0, 4.0, 4.0];
        let b = [2.0, 1.0, 3.0, 2.0, 4.0, 1.0];
        let less = permutation(&a, &b, Hypothesis::Less, 462, 1).unwrap();
        assert!(less.exact);
        close(less.p, 0.06277056277056277, 1e-12);
        let greater = permutation(&a, &b, Hypothesis::Greater, 462, 1).unwrap();
        close(greater.p, 0.9826839826839827, 1e-12);
        // Swapping the groups enumerates B's subsets and mirrors the tails.
        let swapped = permutation(&b, &a, Hypothesis::Greater, 462, 1).unwrap();
        close(swapped.p, 0.06277056277056277, 1e-12);
    }

    /// The random splits as first written: `random_range` for each place,
    /// the chosen values summed afterwards.
    fn reference_p(a: &[f64], b: &[f64], hypothesis: Hypothesis, resamples: u64, seed: u64) -> f64 {
        use rand::Rng;
        let pooled: Vec<f64> = a.iter().chain(b).copied().collect();
        let enumerate_b = b.len() <= a.len();
        let size = a.len().min(b.len());
        let observed: f64 = if enumerate_b {
            pooled[a.len()..].iter().sum()
        } else {
            pooled[..a.len()].iter().sum()
        };
        let large_is_extreme = (hypothesis == Hypothesis::Greater) == enumerate_b;
        let tolerance = 100.0 * f64::EPSILON * pooled.iter().map(|v| v.abs()).sum::<f64>();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut shuffled = pooled;
        let n = shuffled.len();
        let mut count = 0u64;
        for _ in 0..resamples {
            for i in 0..size {
                let j = rng.random_range(i..n);
                shuffled.swap(i, j);
            }
            let sum: f64 = shuffled[..size].iter().sum();
            let extreme = if large_is_extreme {
                sum >= observed - tolerance
            } else {
                sum <= observed + tolerance
            };
            count += u64::from(extreme);
        }
        (1 + count) as f64 / (resamples as f64 + 1.0)
    }

    #[test]
    fn random_splits_are_those_of_random_range() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut group = |n: usize, integers: bool| -> Vec<f64> {
            use rand::Rng;
            (0..n)
                .map(|_| {
                    let v: f64 = rng.random_range(-5.0..40.0);
                    if integers { v.round() } else { v }
                })
                .collect()
        };
        let groups = [
            (group(30, true), group(25, true)),
            (group(12, false), group(40, false)),
            (group(60, true), group(61, false)),
            (
                vec![0.0, -0.0, 0.0, 1.0, -0.0, 0.0, -0.0, 0.0],
                vec![-0.0, 0.0, 0.0, -0.0, 2.0, 0.0, -0.0, -0.0],
            ),
        ];
        for (a, b) in &groups {
            for hypothesis in [Hypothesis::Less, Hypothesis::Greater] {
                for seed in [0, 7, u64::MAX] {
                    let drawn = permutation(a, b, hypothesis, 3_000, seed).unwrap();
                    assert!(!drawn.exact);
                    assert_eq!(
                        drawn.p.to_bits(),
                        reference_p(a, b, hypothesis, 3_000, seed).to_bits(),
                        "{} and {} values, {hypothesis:?}, seed {seed}",
                        a.len(),
                        b.len()
                    );
                }
            }
        }
    }

    /// 8 and 8 values, 12870 splits: exact p 0.01017871017871018 ('less'),
    /// 0.9973581973581973 ('greater').
    #[test]
    fn random_splits_are_reproducible_and_near_the_exact_p() {
        let a = [3.0, 5.0, 2.0, 4.0, 4.0, 6.0, 3.0, 5.0];
        let b = [2.0, 1.0, 3.0, 2.0, 4.0, 1.0, 2.0, 3.0];
        let exact = permutation(&a, &b, Hypothesis::Less, 12_870, 0).unwrap();
        assert_eq!((exact.exact, exact.resamples), (true, 12_870));
        close(exact.p, 0.01017871017871018, 1e-12);
        close(
            permutation(&a, &b, Hypothesis::Greater, 20_000, 0).unwrap().p,
            0.9973581973581973,
            1e-12,
        );

        let resamples = 4_000;
        for (hypothesis, exact_p) in [
            (Hypothesis::Less, 0.01017871017871018),
            (Hypothesis::Greater, 0.9973581973581973),
        ] {
            let drawn = permutation(&a, &b, hypothesis, resamples, 42).unwrap();
            assert_eq!(drawn, permutation(&a, &b, hypothesis, resamples, 42).unwrap());
            assert_eq!((drawn.exact, drawn.resamples), (false, resamples));
            // Within four standard errors of a proportion from 4000 draws.
            let se = (exact_p * (1.0 - exact_p) / resamples as f64).sqrt();
            close(drawn.p, exact_p, 4.0 * se + 1.0 / resamples as f64);
        }
        let other_seed = permutation(&a, &b, Hypothesis::Less, resamples, 43).unwrap();
        assert_ne!(
            other_seed.p,
            permutation(&a, &b, Hypothesis::Less, resamples, 42).unwrap().p
        );
    }
}
