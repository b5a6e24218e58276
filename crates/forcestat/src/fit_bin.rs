//! Unbinned maximum-likelihood fit of the stretched exponential to one set
//! of forces (one angular bin, or all contacts), and the per-bin fits of
//! `P(f_n|α)`.
//!
//! Negative log-likelihood per sample, minimised with argmin's L-BFGS
//! (analytic gradient; Nelder–Mead fallback):
//!
//! `ℓ = −ν ⟨ln f⟩ + ⟨|(f − b)/(2w)|^δ⟩ + ln N(ν, b, w, δ)`,
//!
//! in the unconstrained parameters `η = ln(1 + ν)`, `b`, `ω = ln w`,
//! `d = ln(δ − 1)` (so `ν > −1`, `w > 0`, `δ > 1`). The gradient of `ln N`
//! is the model expectation of `∂ ln g`, by the same quadrature as `N`.
//! Uncertainties: inverse of `n` times the Hessian of `ℓ` (central
//! differences of the analytic gradient), mapped to `(ν, b, w, δ)` by the
//! Jacobian of the reparametrisation.
//!
//! The first moment is not constrained here: for a conditional bin it is
//! the bin's own mean `f̄_n(α)`, not 1 (docs/physics.md §8.4). For `δ = 2` the
//! MLE reproduces the sample mean exactly; the fit reports `model_mean`
//! beside `sample_mean` so the difference is visible for `δ ≠ 2`.

use crate::error::{ForcestatError, Result};
use crate::goodness::{GoodnessOfFit, goodness_of_fit};
use crate::histogram::AngularBinning;
use crate::linalg::invert;
use crate::optimize::{Objective, hessian, minimise};
use crate::quadrature::gl64;
use crate::sample::ContactSet;
use crate::stretched_exp::{StretchedExp, push_nodes};
use serde::{Deserialize, Serialize};

/// Options of the per-bin fit.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BinFitOptions {
    /// Maximum L-BFGS iterations. Default 200.
    pub max_iters: u64,
    /// Gradient-norm tolerance on the per-sample NLL. Default 1e-6 (a
    /// parameter offset of order 1e-6, far below statistical errors).
    pub grad_tolerance: f64,
    /// Start point; `None` picks the best of a few moment-based guesses. Default `None`.
    pub initial: Option<StretchedExp>,
    /// Fewest positive samples to attempt a fit. Default 50.
    pub min_samples: usize,
    /// Equal-count bins of the χ² goodness of fit. Default 20.
    pub chi2_bins: usize,
}

impl Default for BinFitOptions {
    fn default() -> Self {
        Self {
            max_iters: 200,
            grad_tolerance: 1e-6,
            initial: None,
            min_samples: 50,
            chi2_bins: 20,
        }
    }
}

/// One-standard-deviation uncertainties of `(ν, b, w, δ)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StretchedExpErrors {
    /// σ(ν).
    pub nu: f64,
    /// σ(b).
    pub b: f64,
    /// σ(w).
    pub w: f64,
    /// σ(δ).
    pub delta: f64,
}

/// Result of a stretched-exponential fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StretchedExpFit {
    /// Fitted parameters.
    pub params: StretchedExp,
    /// Their standard errors (from the inverse Hessian).
    pub errors: StretchedExpErrors,
    /// Covariance of `(ν, b, w, δ)` in that order.
    pub covariance: Vec<Vec<f64>>,
    /// Positive samples used.
    pub n: usize,
    /// Samples `≤ 0` left out (`ln f` undefined).
    pub excluded_non_positive: usize,
    /// Sample mean of the used forces.
    pub sample_mean: f64,
    /// Mean of the fitted distribution.
    pub model_mean: f64,
    /// Negative log-likelihood (total, not per sample).
    pub neg_log_likelihood: f64,
    /// Optimiser iterations.
    pub iterations: u64,
    /// True if the gradient tolerance was met.
    pub converged: bool,
    /// Optimiser termination message.
    pub termination: String,
    /// KS and χ² of the fit.
    pub goodness: GoodnessOfFit,
}

struct BinObjective {
    f: Vec<f64>,
    mean_ln_f: f64,
    nodes: RefNodes,
}

type RefNodes = std::cell::RefCell<Vec<(f64, f64)>>;

fn natural(x: &[f64]) -> (f64, f64, f64, f64) {
    (x[0].exp() - 1.0, x[1], x[2].exp(), 1.0 + x[3].exp())
}

fn internal(p: &StretchedExp) -> Vec<f64> {
    vec![
        (1.0 + p.nu).ln(),
        p.b,
        p.w.ln(),
        (p.delta - 1.0).max(1e-3).ln(),
    ]
}

/// `(|u|^δ, |u|^δ ln|u|, δ|u|^δ/u)` with the `u = 0` limits; shared with
/// the joint fit's likelihood.
#[inline]
pub(crate) fn pow_terms(u: f64, delta: f64) -> (f64, f64, f64) {
    let a = u.abs();
    if a == 0.0 {
        return (0.0, 0.0, 0.0);
    }
    let la = a.ln();
    let p = (delta * la).exp();
    (p, p * la, delta * p / u)
}

impl Objective for BinObjective {
    fn eval(&self, x: &[f64], grad: &mut [f64]) -> f64 {
        let (nu, b, w, delta) = natural(x);
        let inv2w = 0.5 / w;
        let n = self.f.len() as f64;
        // Sample part.
        let (mut sp, mut spl, mut sd) = (0.0, 0.0, 0.0);
        for &f in &self.f {
            let (p, pl, d) = pow_terms((f - b) * inv2w, delta);
            sp += p;
            spl += pl;
            sd += d;
        }
        let (sp, spl, sd) = (sp / n, spl / n, sd / n);
        // Normalisation part and model expectations of ∂ ln g.
        let mut nodes = self.nodes.borrow_mut();
        nodes.clear();
        push_nodes(nu, b, w, delta, gl64(), &mut nodes);
        let mut lv = Vec::with_capacity(nodes.len());
        let mut m = f64::NEG_INFINITY;
        for &(f, _) in nodes.iter() {
            let (p, _, _) = pow_terms((f - b) * inv2w, delta);
            let l = nu * f.ln() - p;
            m = m.max(l);
            lv.push(l);
        }
        let (mut z, mut e_lnf, mut e_d, mut e_p, mut e_pl) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (&(f, wt), &l) in nodes.iter().zip(&lv) {
            let g = wt * (l - m).exp();
            let (p, pl, d) = pow_terms((f - b) * inv2w, delta);
            z += g;
            e_lnf += g * f.ln();
            e_d += g * d;
            e_p += g * p;
            e_pl += g * pl;
        }
        let ln_n = m + z.ln();
        let (e_lnf, e_d, e_p, e_pl) = (e_lnf / z, e_d / z, e_p / z, e_pl / z);
        let cost = -nu * self.mean_ln_f + sp + ln_n;
        // ∂ℓ/∂θ = −⟨∂ ln g⟩_data + E_model[∂ ln g], with
        // ∂_ν ln g = ln f, ∂_b ln g = D/(2w), ∂_w ln g = δ|u|^δ/w, ∂_δ ln g = −|u|^δ ln|u|.
        let g_nu = -self.mean_ln_f + e_lnf;
        let g_b = -sd * inv2w + e_d * inv2w;
        let g_w = -delta * sp / w + delta * e_p / w;
        let g_delta = spl - e_pl;
        grad[0] = g_nu * (nu + 1.0);
        grad[1] = g_b;
        grad[2] = g_w * w;
        grad[3] = g_delta * (delta - 1.0);
        cost
    }
}

fn initial_guesses(f: &[f64]) -> Vec<StretchedExp> {
    let n = f.len() as f64;
    let m = f.iter().sum::<f64>() / n;
    let sd = (f.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n)
        .sqrt()
        .max(1e-12 * m.abs().max(1.0));
    [
        (0.3, m, sd / 2f64.sqrt(), 2.0),
        (0.0, 0.8 * m, sd / 1.5, 1.5),
        (1.0, 0.5 * m, 0.5 * sd, 2.0),
        (0.0, 0.0, 0.5 * m, 1.1),
    ]
    .iter()
    .map(|&(nu, b, w, delta)| StretchedExp { nu, b, w, delta })
    .collect()
}

/// That the running sum of `values` stays finite (what a sample mean needs).
pub(crate) fn check_sum_finite(quantity: &'static str, values: &[f64]) -> Result<()> {
    let mut sum = 0.0;
    for (index, v) in values.iter().enumerate() {
        sum += v;
        if !sum.is_finite() {
            return Err(ForcestatError::Overflow { quantity, index });
        }
    }
    Ok(())
}

/// That every force `f` and orientation `alpha` is finite; the first that
/// is not is an [`ForcestatError::InvalidContact`] naming it.
pub(crate) fn check_finite_pairs(f: &[f64], alpha: &[f64]) -> Result<()> {
    for (i, (&v, &a)) in f.iter().zip(alpha).enumerate() {
        if !v.is_finite() || !a.is_finite() {
            return Err(ForcestatError::InvalidContact {
                index: i,
                field: if v.is_finite() { "alpha" } else { "f" },
                value: if v.is_finite() { a } else { v },
                reason: "not finite",
            });
        }
    }
    Ok(())
}

/// Fits `f^ν exp(−|(f − b)/(2w)|^δ)/N` to `samples` by unbinned maximum
/// likelihood (samples `≤ 0` are left out and counted).
///
/// ```
/// use forcestat::fit_bin::{fit_stretched_exp, BinFitOptions};
/// use forcestat::stretched_exp::StretchedExp;
/// use rand::SeedableRng;
/// let truth = StretchedExp::new(0.3, 0.8, 0.35, 1.8).unwrap();
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
/// let f = forcestat::synthetic::sample_stretched_exp(&truth, 20_000, &mut rng);
/// let fit = fit_stretched_exp(&f, &BinFitOptions::default()).unwrap();
/// assert!(fit.converged);
/// assert!((fit.params.b - 0.8).abs() < 5.0 * fit.errors.b);
/// assert!((fit.params.delta - 1.8).abs() < 5.0 * fit.errors.delta);
/// ```
pub fn fit_stretched_exp(samples: &[f64], options: &BinFitOptions) -> Result<StretchedExpFit> {
    if let Some(i) = samples.iter().position(|v| !v.is_finite()) {
        return Err(ForcestatError::InvalidContact {
            index: i,
            field: "f",
            value: samples[i],
            reason: "not finite",
        });
    }
    let f: Vec<f64> = samples.iter().cloned().filter(|&v| v > 0.0).collect();
    check_sum_finite("f", &f)?;
    let excluded = samples.len() - f.len();
    let needed = options.min_samples.max(10);
    if f.len() < needed {
        return Err(ForcestatError::TooFewSamples {
            what: "stretched-exponential fit",
            needed,
            got: f.len(),
        });
    }
    let n = f.len();
    let mean_ln_f = f.iter().map(|v| v.ln()).sum::<f64>() / n as f64;
    let sample_mean = f.iter().sum::<f64>() / n as f64;
    let obj = BinObjective {
        f,
        mean_ln_f,
        nodes: RefNodes::default(),
    };
    let mut g = vec![0.0; 4];
    let starts = match options.initial {
        Some(p) => {
            p.validate()?;
            vec![p]
        }
        None => initial_guesses(&obj.f),
    };
    let x0 = starts
        .iter()
        .map(internal)
        .min_by(|a, b| {
            obj.eval(a, &mut g.clone())
                .total_cmp(&obj.eval(b, &mut g.clone()))
        })
        .unwrap_or_else(|| internal(&starts[0]));
    let min = minimise(&obj, x0, options.max_iters, options.grad_tolerance);
    let (nu, b, w, delta) = natural(&min.x);
    let params = StretchedExp { nu, b, w, delta };
    params.validate().map_err(|e| ForcestatError::FitFailed {
        what: "stretched-exponential fit",
        message: format!("optimiser left the admissible region: {e}"),
    })?;
    let h = hessian(&obj, &min.x);
    let cov = covariance_from_hessian(&h, n, &[nu + 1.0, 1.0, w, delta - 1.0]);
    let errors = StretchedExpErrors {
        nu: cov[0][0].sqrt(),
        b: cov[1][1].sqrt(),
        w: cov[2][2].sqrt(),
        delta: cov[3][3].sqrt(),
    };
    let table = params.cdf_table();
    let goodness = goodness_of_fit(&obj.f, |x| table.cdf(x), 4, options.chi2_bins);
    obj.eval(&min.x, &mut g);
    Ok(StretchedExpFit {
        params,
        errors,
        covariance: cov,
        n,
        excluded_non_positive: excluded,
        sample_mean,
        model_mean: params.mean(),
        neg_log_likelihood: min.cost * n as f64,
        iterations: min.iterations,
        converged: min.converged,
        termination: min.reason,
        goodness,
    })
}

/// Covariance of natural parameters from the Hessian of the per-sample NLL
/// in internal parameters, with a diagonal Jacobian `d natural/d internal`.
/// Entries are NaN if the Hessian is singular.
pub(crate) fn covariance_from_hessian(h: &[Vec<f64>], n: usize, jac_diag: &[f64]) -> Vec<Vec<f64>> {
    let k = h.len();
    let scaled: Vec<Vec<f64>> = h
        .iter()
        .map(|r| r.iter().map(|v| v * n as f64).collect())
        .collect();
    match invert(&scaled) {
        Some(c) => (0..k)
            .map(|i| {
                (0..k)
                    .map(|j| c[i][j] * jac_diag[i] * jac_diag[j])
                    .collect()
            })
            .collect(),
        None => vec![vec![f64::NAN; k]; k],
    }
}

/// Options of the per-bin fits of `P(f_n|α)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct AngularFitOptions {
    /// Angular binning. Default 12 bins of 15° from 0.
    pub binning: AngularBinning,
    /// Options of each bin's fit.
    pub fit: BinFitOptions,
}

/// Fit of one angular bin (failures are data, not errors, so one sparse bin
/// does not lose the others).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AngularBinFit {
    /// Bin index.
    pub bin: usize,
    /// Lower edge (read modulo π).
    pub alpha_lo: f64,
    /// Upper edge.
    pub alpha_hi: f64,
    /// Centre, folded into `[0, π)`.
    pub alpha_center: f64,
    /// Contacts in the bin.
    pub n: usize,
    /// Mean normalised force in the bin, `f̄_n(α_k)`.
    pub mean_f: f64,
    /// The fit, if it succeeded.
    pub fit: Option<StretchedExpFit>,
    /// Why the fit failed, if it did.
    pub failure: Option<String>,
}

/// Splits normalised forces by angular bin.
pub(crate) fn split_by_bin(f: &[f64], alpha: &[f64], binning: &AngularBinning) -> Vec<Vec<f64>> {
    let mut bins = vec![Vec::new(); binning.bins];
    for (&x, &a) in f.iter().zip(alpha) {
        bins[binning.bin_of(a)].push(x);
    }
    bins
}

/// Per-bin fits of `P(f|α_k)` on forces `f` (normalise them first, e.g.
/// with [`ContactSet::normalised_f_n`]) and orientations `alpha`.
pub fn fit_angular_bins_slices(
    f: &[f64],
    alpha: &[f64],
    options: &AngularFitOptions,
) -> Result<Vec<AngularBinFit>> {
    options.binning.validate()?;
    if f.len() != alpha.len() {
        return Err(ForcestatError::LengthMismatch {
            field: "alpha",
            expected: f.len(),
            got: alpha.len(),
        });
    }
    check_finite_pairs(f, alpha)?;
    check_sum_finite("f", f)?;
    let bins = split_by_bin(f, alpha, &options.binning);
    let b = &options.binning;
    Ok(bins
        .iter()
        .enumerate()
        .map(|(k, data)| {
            let (fit, failure) = match fit_stretched_exp(data, &options.fit) {
                Ok(fit) => (Some(fit), None),
                Err(e) => (None, Some(e.to_string())),
            };
            AngularBinFit {
                bin: k,
                alpha_lo: b.lower_edge(k),
                alpha_hi: b.lower_edge(k + 1),
                alpha_center: b.center(k),
                n: data.len(),
                mean_f: data.iter().sum::<f64>() / data.len().max(1) as f64,
                fit,
                failure,
            }
        })
        .collect())
}

/// Per-bin fits of `P(f_n|α)` with `f_n = F_n/⟨F_n⟩`.
pub fn fit_angular_bins(
    set: &ContactSet,
    options: &AngularFitOptions,
) -> Result<Vec<AngularBinFit>> {
    let f = set.normalised_f_n()?;
    fit_angular_bins_slices(&f, set.alpha(), options)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::sample_stretched_exp;
    use rand::SeedableRng;

    #[test]
    fn gradient_matches_finite_differences() {
        let truth = StretchedExp::new(0.4, 0.9, 0.3, 1.7).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let f = sample_stretched_exp(&truth, 500, &mut rng);
        let obj = BinObjective {
            mean_ln_f: f.iter().map(|v| v.ln()).sum::<f64>() / f.len() as f64,
            f,
            nodes: RefNodes::default(),
        };
        let x = vec![0.2, 0.7, -1.0, -0.4];
        let mut g = vec![0.0; 4];
        obj.eval(&x, &mut g);
        for i in 0..4 {
            let h = 1e-6;
            let mut xp = x.clone();
            let mut xm = x.clone();
            xp[i] += h;
            xm[i] -= h;
            let mut tmp = vec![0.0; 4];
            let fd = (obj.eval(&xp, &mut tmp) - obj.eval(&xm, &mut tmp)) / (2.0 * h);
            assert!(
                (fd - g[i]).abs() < 1e-6 * (1.0 + g[i].abs()),
                "param {i}: {fd} vs {}",
                g[i]
            );
        }
    }

    #[test]
    fn rejects_too_few_and_non_finite_samples() {
        assert!(matches!(
            fit_stretched_exp(&[1.0; 5], &BinFitOptions::default()),
            Err(ForcestatError::TooFewSamples { .. })
        ));
        assert!(matches!(
            fit_stretched_exp(&[1.0, f64::NAN], &BinFitOptions::default()),
            Err(ForcestatError::InvalidContact { index: 1, .. })
        ));
    }
}
