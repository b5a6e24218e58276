//! Goodness of fit: Kolmogorov–Smirnov distance (with its asymptotic
//! p-value) and a Pearson χ² per degree of freedom on bins of equal sample
//! count.
//!
//! Both are computed with parameters fitted to the same data, so the
//! p-value is optimistic (Lilliefors effect) and the χ² dof subtracts the
//! number of fitted parameters; use them to compare and flag fits, not as
//! exact tests. Contacts are correlated in real packings, which inflates
//! both statistics further.

use serde::{Deserialize, Serialize};

/// Goodness-of-fit summary of one fit.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GoodnessOfFit {
    /// KS distance `D = sup |F_n(f) − F(f)|`.
    pub ks_distance: f64,
    /// Asymptotic KS p-value `Q_KS((√n + 0.12 + 0.11/√n) D)`.
    pub ks_p_value: f64,
    /// Pearson `χ² = Σ (O − E)²/E`.
    pub chi2: f64,
    /// Degrees of freedom `bins − 1 − fitted parameters`.
    pub dof: usize,
    /// `χ²/dof` (NaN if `dof = 0`).
    pub chi2_per_dof: f64,
}

/// KS distance of `sorted` samples from the CDF `cdf`.
///
/// ```
/// let d = forcestat::goodness::ks_distance(&[0.25, 0.75], |x| x);
/// assert!((d - 0.25).abs() < 1e-15);
/// ```
pub fn ks_distance(sorted: &[f64], cdf: impl Fn(f64) -> f64) -> f64 {
    let n = sorted.len() as f64;
    sorted
        .iter()
        .enumerate()
        .map(|(i, &x)| {
            let c = cdf(x);
            (c - i as f64 / n).abs().max(((i + 1) as f64 / n - c).abs())
        })
        .fold(0.0, f64::max)
}

/// Asymptotic Kolmogorov p-value with Stephens' finite-`n` correction.
///
/// ```
/// let p = forcestat::goodness::kolmogorov_p_value(0.0, 100);
/// assert_eq!(p, 1.0);
/// // λ = (√n + 0.12 + 0.11/√n) D = 1.358 is the 5% point of Q_KS.
/// let p = forcestat::goodness::kolmogorov_p_value(1.358 / 10.131, 100);
/// assert!((p - 0.05).abs() < 1e-3);
/// ```
pub fn kolmogorov_p_value(d: f64, n: usize) -> f64 {
    let sn = (n as f64).sqrt();
    let lambda = (sn + 0.12 + 0.11 / sn) * d;
    if lambda < 0.2 {
        return 1.0;
    }
    let mut s = 0.0;
    for k in 1..=100 {
        let kf = k as f64;
        let term = (-2.0 * kf * kf * lambda * lambda).exp();
        s += if k % 2 == 1 { term } else { -term };
        if term < 1e-17 {
            break;
        }
    }
    (2.0 * s).clamp(0.0, 1.0)
}

/// Pearson χ² on `bins` bins of equal sample count, expected counts from `cdf`.
/// Returns `(χ², dof)`.
pub fn chi2_equal_count(
    sorted: &[f64],
    cdf: impl Fn(f64) -> f64,
    bins: usize,
    fitted: usize,
) -> (f64, usize) {
    let n = sorted.len();
    let bins = bins.min(n / 5).max(1);
    let mut chi2 = 0.0;
    let mut prev_c = 0.0;
    let mut prev_i = 0;
    for k in 1..=bins {
        let (i, c) = if k == bins {
            (n, 1.0)
        } else {
            let i = k * n / bins;
            // Edge between two samples so the observed count is exact.
            let edge = 0.5 * (sorted[i - 1] + sorted[i]);
            (i, cdf(edge))
        };
        let obs = (i - prev_i) as f64;
        let exp = (c - prev_c) * n as f64;
        chi2 += if exp > 0.0 {
            (obs - exp).powi(2) / exp
        } else if obs > 0.0 {
            f64::INFINITY
        } else {
            0.0
        };
        prev_c = c;
        prev_i = i;
    }
    (chi2, bins.saturating_sub(1 + fitted))
}

/// KS and χ² of `samples` (any order) against a fitted CDF with `fitted`
/// free parameters, using `bins` equal-count χ² bins.
pub fn goodness_of_fit(
    samples: &[f64],
    cdf: impl Fn(f64) -> f64,
    fitted: usize,
    bins: usize,
) -> GoodnessOfFit {
    let mut s = samples.to_vec();
    s.sort_by(f64::total_cmp);
    let d = ks_distance(&s, &cdf);
    let (chi2, dof) = chi2_equal_count(&s, &cdf, bins, fitted);
    GoodnessOfFit {
        ks_distance: d,
        ks_p_value: kolmogorov_p_value(d, s.len()),
        chi2,
        dof,
        chi2_per_dof: if dof > 0 { chi2 / dof as f64 } else { f64::NAN },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn uniform_samples_pass_and_shifted_fail() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let x: Vec<f64> = (0..4000).map(|_| rng.random::<f64>()).collect();
        let g = goodness_of_fit(&x, |v| v.clamp(0.0, 1.0), 0, 20);
        assert!(g.ks_p_value > 0.01, "{g:?}");
        assert!(g.chi2_per_dof < 2.0, "{g:?}");
        let bad = goodness_of_fit(&x, |v| (v * 1.1).clamp(0.0, 1.0), 0, 20);
        assert!(bad.ks_p_value < 1e-6 && bad.chi2_per_dof > 5.0, "{bad:?}");
    }
}
