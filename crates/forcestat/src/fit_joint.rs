//! Unbinned maximum-likelihood fit of the joint model [`JointParams`] with
//! the paper's two constraints, `∬ P = 1` (numerical `N`) and
//! `∬ f P = target` (default: the sample mean, 1 for normalised forces).
//!
//! The first-moment constraint is imposed exactly by scale invariance: the
//! family maps to itself under `f → λf, b → λb, w → λw`, so with
//! `ρ = b/w` fixed the model mean is proportional to `w`. The optimiser
//! works on `x = (ln(1+ν), ρ, ln(δ−1), a_b cos 2θ_b, a_b sin 2θ_b)` and `w`
//! follows from the constraint, `w = target/m̂(x)`, with `m̂` the mean at
//! `w = 1`. That leaves the paper's 4 free shape parameters plus the phase.
//! The gradient is analytic (including `∂w/∂x` through the constraint);
//! uncertainties come from the inverse Hessian, mapped to
//! `(ν, b, w, δ, a_b, θ_b)` by a numerical Jacobian.

use crate::error::{ForcestatError, Result};
use crate::goodness::{GoodnessOfFit, chi2_equal_count, kolmogorov_p_value, ks_distance};
use crate::histogram::AngularBinning;
use crate::joint::{ALPHA_NODES, ImpliedAnisotropies, JointParams};
use crate::linalg::{invert, propagate};
use crate::optimize::{Objective, hessian, minimise};
use crate::quadrature::{gl8, gl32};
use crate::sample::{ContactSet, fold_angle};
use crate::stretched_exp::push_nodes;
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::f64::consts::PI;

/// Options of the joint fit.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointFitOptions {
    /// Maximum L-BFGS iterations. Default 300.
    pub max_iters: u64,
    /// Gradient-norm tolerance on the per-sample NLL. Default 1e-6.
    pub grad_tolerance: f64,
    /// Required model mean `∬ f P`; `None` uses the sample mean. Default `None`.
    pub target_mean: Option<f64>,
    /// Start point; `None` tries a few generic guesses. Default `None`.
    pub initial: Option<JointParams>,
    /// Angular binning of the α-marginal χ². Default 12 bins.
    pub alpha_binning: AngularBinning,
    /// Equal-count bins of the f-marginal χ². Default 20.
    pub chi2_bins: usize,
}

impl Default for JointFitOptions {
    fn default() -> Self {
        Self {
            max_iters: 300,
            grad_tolerance: 1e-6,
            target_mean: None,
            initial: None,
            alpha_binning: AngularBinning::default(),
            chi2_bins: 20,
        }
    }
}

/// Standard errors of the joint parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointErrors {
    /// σ(ν).
    pub nu: f64,
    /// σ(b).
    pub b: f64,
    /// σ(w).
    pub w: f64,
    /// σ(δ).
    pub delta: f64,
    /// σ(a_b).
    pub a_b: f64,
    /// σ(θ_b), radians.
    pub theta_b: f64,
}

impl JointErrors {
    /// The square roots of the covariance's diagonal, in the order
    /// (ν, b, w, δ, a_b, θ_b).
    fn from_covariance(cov: &[Vec<f64>]) -> JointErrors {
        JointErrors {
            nu: cov[0][0].sqrt(),
            b: cov[1][1].sqrt(),
            w: cov[2][2].sqrt(),
            delta: cov[3][3].sqrt(),
            a_b: cov[4][4].sqrt(),
            theta_b: cov[5][5].sqrt(),
        }
    }
}

/// Result of the joint fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointFit {
    /// Fitted parameters (`a_b ≥ 0`, `θ_b` the direction of largest `b`).
    pub params: JointParams,
    /// Standard errors.
    pub errors: JointErrors,
    /// Covariance of `(ν, b, w, δ, a_b, θ_b)` (rank 5: `w` is constrained).
    pub covariance: Vec<Vec<f64>>,
    /// Normalisation `N`.
    pub norm: f64,
    /// The imposed mean.
    pub target_mean: f64,
    /// Positive samples used.
    pub n: usize,
    /// Samples with `f ≤ 0` left out.
    pub excluded_non_positive: usize,
    /// Total negative log-likelihood.
    pub neg_log_likelihood: f64,
    /// Optimiser iterations.
    pub iterations: u64,
    /// True if the gradient tolerance was met.
    pub converged: bool,
    /// Optimiser termination message.
    pub termination: String,
    /// KS and χ² of the implied f-marginal against the forces.
    pub goodness: GoodnessOfFit,
    /// Pearson χ² of the implied α-marginal on the angular bins.
    pub alpha_chi2: f64,
    /// Its degrees of freedom (`bins − 1`; the fit is not tuned to these bins).
    pub alpha_dof: usize,
    /// Anisotropies implied by the fitted model.
    pub implied: ImpliedAnisotropies,
}

/// A fitted δ below 1 + this margin is at the lower bound of the
/// parametrisation δ = 1 + e^d: the likelihood wants δ ≤ 1, the stretched
/// exponential does not describe the data, and δ is not a measurement.
pub const DELTA_BOUND_MARGIN: f64 = 1e-2;

impl JointFit {
    /// Whether δ ended at its lower bound ([`DELTA_BOUND_MARGIN`]).
    pub fn delta_at_bound(&self) -> bool {
        self.params.delta < 1.0 + DELTA_BOUND_MARGIN
    }
}

/// Reused quadrature nodes and log-integrand values.
type Scratch = RefCell<(Vec<(f64, f64)>, Vec<f64>)>;

struct JointObjective {
    f: Vec<f64>,
    cos2: Vec<f64>,
    sin2: Vec<f64>,
    mean_ln_f: f64,
    target: f64,
    scratch: Scratch,
}

/// Model moments at `w = 1`.
struct ModelMoments {
    ln_norm1: f64,
    mean1: f64,
    /// `E[∂_k ln g]` for k = ν, ρ, δ, c, s.
    e_d: [f64; 5],
    /// `∂ ln m̂/∂k`.
    dln_mean: [f64; 5],
}

fn nat(x: &[f64]) -> (f64, f64, f64, f64, f64) {
    (x[0].exp() - 1.0, x[1], 1.0 + x[2].exp(), x[3], x[4])
}

#[inline]
fn pow_terms(u: f64, delta: f64) -> (f64, f64, f64) {
    let a = u.abs();
    if a == 0.0 {
        return (0.0, 0.0, 0.0);
    }
    let la = a.ln();
    let p = (delta * la).exp();
    (p, p * la, delta * p / u)
}

impl JointObjective {
    /// The objective of the contacts `f` (f > 0) at folded orientations
    /// `alpha`, with first moment fixed to `target`.
    fn new(f: Vec<f64>, alpha: &[f64], target: f64) -> JointObjective {
        JointObjective {
            mean_ln_f: f.iter().map(|v| v.ln()).sum::<f64>() / f.len() as f64,
            cos2: alpha.iter().map(|a| (2.0 * a).cos()).collect(),
            sin2: alpha.iter().map(|a| (2.0 * a).sin()).collect(),
            f,
            target,
            scratch: RefCell::new((Vec::new(), Vec::new())),
        }
    }

    fn moments(&self, x: &[f64]) -> ModelMoments {
        let (nu, rho, delta, c, s) = nat(x);
        let mut scratch = self.scratch.borrow_mut();
        let (nodes, lv) = &mut *scratch;
        let m_alpha = ALPHA_NODES;
        // First pass: log integrand, for a global maximum.
        let mut per_alpha = Vec::with_capacity(m_alpha);
        nodes.clear();
        lv.clear();
        for j in 0..m_alpha {
            let a = PI * j as f64 / m_alpha as f64;
            let (s2, c2) = (2.0 * a).sin_cos();
            let h = 1.0 + c * c2 + s * s2;
            let beta = rho * h;
            let start = nodes.len();
            push_nodes(nu, beta, 1.0, delta, gl32(), nodes);
            per_alpha.push((start, nodes.len(), h, c2, s2, beta));
        }
        let mut mx = f64::NEG_INFINITY;
        for &(start, end, _, _, _, beta) in &per_alpha {
            for &(f, _) in &nodes[start..end] {
                let (p, _, _) = pow_terms(0.5 * (f - beta), delta);
                let l = nu * f.ln() - p;
                mx = mx.max(l);
                lv.push(l);
            }
        }
        let (mut z, mut m1) = (0.0, 0.0);
        let mut a_k = [0.0; 5];
        let mut b_k = [0.0; 5];
        for &(start, end, h, c2, s2, beta) in &per_alpha {
            for i in start..end {
                let (f, wt) = nodes[i];
                let g = wt * (lv[i] - mx).exp();
                let (_, pl, d) = pow_terms(0.5 * (f - beta), delta);
                let dk = [
                    f.ln(),
                    0.5 * d * h,
                    -pl,
                    0.5 * d * rho * c2,
                    0.5 * d * rho * s2,
                ];
                z += g;
                m1 += g * f;
                for k in 0..5 {
                    a_k[k] += g * dk[k];
                    b_k[k] += g * f * dk[k];
                }
            }
        }
        let mut e_d = [0.0; 5];
        let mut dln_mean = [0.0; 5];
        for k in 0..5 {
            e_d[k] = a_k[k] / z;
            dln_mean[k] = b_k[k] / m1 - a_k[k] / z;
        }
        ModelMoments {
            ln_norm1: mx + z.ln() + (2.0 * PI / m_alpha as f64).ln(),
            mean1: m1 / z,
            e_d,
            dln_mean,
        }
    }

    fn params(&self, x: &[f64]) -> (JointParams, ModelMoments) {
        let mm = self.moments(x);
        let (nu, rho, delta, c, s) = nat(x);
        let w = self.target / mm.mean1;
        (
            JointParams {
                nu,
                b: rho * w,
                w,
                delta,
                a_b: c.hypot(s),
                theta_b: fold_angle(0.5 * s.atan2(c)),
            },
            mm,
        )
    }
}

impl Objective for JointObjective {
    fn eval(&self, x: &[f64], grad: &mut [f64]) -> f64 {
        let (nu, rho, delta, c, s) = nat(x);
        let mm = self.moments(x);
        let w = self.target / mm.mean1;
        let inv2w = 0.5 / w;
        let n = self.f.len() as f64;
        let (mut sp, mut spl) = (0.0, 0.0);
        let (mut sdh, mut sdc, mut sds, mut sdf) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..self.f.len() {
            let f = self.f[i];
            let h = 1.0 + c * self.cos2[i] + s * self.sin2[i];
            let u = f * inv2w - 0.5 * rho * h;
            let (p, pl, d) = pow_terms(u, delta);
            sp += p;
            spl += pl;
            sdh += d * h;
            sdc += d * self.cos2[i];
            sds += d * self.sin2[i];
            sdf += d * f;
        }
        let ln_w = w.ln();
        let cost = -nu * self.mean_ln_f + sp / n + (nu + 1.0) * ln_w + mm.ln_norm1;
        // Partials at fixed w (k = ν, ρ, δ, c, s).
        let ds = [
            -self.mean_ln_f,
            -0.5 * sdh / n,
            spl / n,
            -0.5 * rho * sdc / n,
            -0.5 * rho * sds / n,
        ];
        let dn = [ln_w + mm.e_d[0], mm.e_d[1], mm.e_d[2], mm.e_d[3], mm.e_d[4]];
        let d_w = -sdf / n * inv2w / w + (nu + 1.0) / w;
        let jac = [nu + 1.0, 1.0, delta - 1.0, 1.0, 1.0];
        for k in 0..5 {
            let dw_dk = -w * mm.dln_mean[k];
            grad[k] = (ds[k] + dn[k] + d_w * dw_dk) * jac[k];
        }
        cost
    }
}

fn internal(p: &JointParams, target: f64) -> Vec<f64> {
    let _ = target;
    vec![
        (1.0 + p.nu).ln(),
        p.b / p.w,
        (p.delta - 1.0).max(1e-3).ln(),
        p.a_b * (2.0 * p.theta_b).cos(),
        p.a_b * (2.0 * p.theta_b).sin(),
    ]
}

/// Fits the joint model to forces `f` (normalise first) and orientations
/// `alpha`.
pub fn fit_joint_slices(f: &[f64], alpha: &[f64], options: &JointFitOptions) -> Result<JointFit> {
    let (fv, av) = positive_samples(f, alpha, options)?;
    let n = fv.len();
    let sample_mean = fv.iter().sum::<f64>() / n as f64;
    let target = options.target_mean.unwrap_or(sample_mean);
    if !(target.is_finite() && target > 0.0) {
        return Err(ForcestatError::InvalidParameter {
            name: "target_mean",
            value: target,
            reason: "must be finite and > 0",
        });
    }
    let obj = JointObjective::new(fv, &av, target);
    let x0 = starting_point(&obj, options, target)?;
    let min = minimise(&obj, x0, options.max_iters, options.grad_tolerance);
    let (params, _) = obj.params(&min.x);
    params.validate().map_err(|e| ForcestatError::FitFailed {
        what: "joint fit",
        message: format!("optimiser left the admissible region: {e}"),
    })?;
    let cov = covariance(&obj, &min.x, n);
    let norm = params.norm();
    let (goodness, alpha_chi2, alpha_dof) = joint_goodness(&params, norm, &obj.f, &av, options);
    Ok(JointFit {
        params,
        errors: JointErrors::from_covariance(&cov),
        covariance: cov,
        norm,
        target_mean: target,
        n,
        excluded_non_positive: f.len() - n,
        neg_log_likelihood: min.cost * n as f64,
        iterations: min.iterations,
        converged: min.converged,
        termination: min.reason,
        goodness,
        alpha_chi2,
        alpha_dof,
        implied: params.implied_anisotropies()?,
    })
}

/// The contacts the joint fit uses: finite, with f > 0 (at least 100), and
/// their orientations folded into [0, π).
fn positive_samples(
    f: &[f64],
    alpha: &[f64],
    options: &JointFitOptions,
) -> Result<(Vec<f64>, Vec<f64>)> {
    if f.len() != alpha.len() {
        return Err(ForcestatError::LengthMismatch {
            field: "alpha",
            expected: f.len(),
            got: alpha.len(),
        });
    }
    options.alpha_binning.validate()?;
    crate::fit_bin::check_finite_pairs(f, alpha)?;
    let keep: Vec<usize> = (0..f.len()).filter(|&i| f[i] > 0.0).collect();
    if keep.len() < 100 {
        return Err(ForcestatError::TooFewSamples {
            what: "joint fit",
            needed: 100,
            got: keep.len(),
        });
    }
    let fv: Vec<f64> = keep.iter().map(|&i| f[i]).collect();
    let av: Vec<f64> = keep.iter().map(|&i| fold_angle(alpha[i])).collect();
    crate::fit_bin::check_sum_finite("f", &fv)?;
    Ok((fv, av))
}

/// The optimiser's start: the user's initial parameters, or the best (by
/// likelihood) of four spread-out points in the internal coordinates.
fn starting_point(
    obj: &JointObjective,
    options: &JointFitOptions,
    target: f64,
) -> Result<Vec<f64>> {
    let starts: Vec<Vec<f64>> = match options.initial {
        Some(p) => {
            p.validate()?;
            vec![internal(&p, target)]
        }
        None => [
            (0.3, 2.2, 2.0),
            (0.0, 1.5, 1.5),
            (1.0, 3.0, 2.0),
            (0.0, 0.1, 1.1),
        ]
        .iter()
        .map(|&(nu, rho, delta): &(f64, f64, f64)| {
            vec![(1.0 + nu).ln(), rho, (delta - 1.0).ln(), 0.0, 0.0]
        })
        .collect(),
    };
    let g = vec![0.0; 5];
    Ok(starts
        .iter()
        .min_by(|a, b| {
            obj.eval(a, &mut g.clone())
                .total_cmp(&obj.eval(b, &mut g.clone()))
        })
        .cloned()
        .unwrap_or_else(|| starts[0].clone()))
}

/// Covariance of (ν, b, w, δ, a_b, θ_b) at the optimum `x` of `n`
/// contacts: the inverse Hessian of the total negative log-likelihood in
/// the internal coordinates, mapped by the Jacobian of the parameters
/// (numerical for ν, b, w, δ; analytic for a_b = |(c, s)|,
/// θ_b = ½ atan2(s, c)). NaN when the Hessian is singular.
fn covariance(obj: &JointObjective, x: &[f64], n: usize) -> Vec<Vec<f64>> {
    let h = hessian(obj, x);
    let scaled: Vec<Vec<f64>> = h
        .iter()
        .map(|r| r.iter().map(|v| v * n as f64).collect())
        .collect();
    let Some(cx) = invert(&scaled) else {
        return vec![vec![f64::NAN; 6]; 6];
    };
    let to_vec = |p: JointParams| [p.nu, p.b, p.w, p.delta];
    let mut jac = vec![vec![0.0; 5]; 6];
    for k in 0..5 {
        let step = 1e-6 * (1.0 + x[k].abs());
        let mut xp = x.to_vec();
        let mut xm = x.to_vec();
        xp[k] += step;
        xm[k] -= step;
        let (pp, _) = obj.params(&xp);
        let (pm, _) = obj.params(&xm);
        let (vp, vm) = (to_vec(pp), to_vec(pm));
        for r in 0..4 {
            jac[r][k] = (vp[r] - vm[r]) / (2.0 * step);
        }
    }
    let (c, s) = (x[3], x[4]);
    let r2 = (c * c + s * s).max(1e-300);
    let r = r2.sqrt();
    jac[4][3] = c / r;
    jac[4][4] = s / r;
    jac[5][3] = -0.5 * s / r2;
    jac[5][4] = 0.5 * c / r2;
    propagate(&jac, &cx)
}

/// The f-marginal CDF of a joint model on a grid, for goodness of fit.
pub(crate) fn marginal_cdf(params: &JointParams, norm: f64, cells: usize) -> (Vec<f64>, Vec<f64>) {
    let hi = params.f_max();
    let x: Vec<f64> = (0..=cells).map(|i| hi * i as f64 / cells as f64).collect();
    let mut c = vec![0.0; x.len()];
    for i in 0..cells {
        c[i + 1] = c[i] + gl8().integrate(x[i], x[i + 1], |f| params.marginal_f(f, norm));
    }
    (x, c)
}

fn interp(x: &[f64], c: &[f64], f: f64) -> f64 {
    if f <= x[0] {
        return 0.0;
    }
    let last = x.len() - 1;
    if f >= x[last] {
        return c[last];
    }
    let i = x.partition_point(|&v| v <= f) - 1;
    let t = (f - x[i]) / (x[i + 1] - x[i]);
    c[i] + t * (c[i + 1] - c[i])
}

fn joint_goodness(
    params: &JointParams,
    norm: f64,
    f: &[f64],
    alpha: &[f64],
    options: &JointFitOptions,
) -> (GoodnessOfFit, f64, usize) {
    // Fine grid: linear interpolation error ~ h² P'/8 ≈ 1e-6, below KS resolution.
    let (x, c) = marginal_cdf(params, norm, 1500);
    let cdf = |v: f64| interp(&x, &c, v);
    let mut s = f.to_vec();
    s.sort_by(f64::total_cmp);
    let d = ks_distance(&s, cdf);
    let (chi2, dof) = chi2_equal_count(&s, cdf, options.chi2_bins, 5);
    let goodness = GoodnessOfFit {
        ks_distance: d,
        ks_p_value: kolmogorov_p_value(d, s.len()),
        chi2,
        dof,
        chi2_per_dof: if dof > 0 { chi2 / dof as f64 } else { f64::NAN },
    };
    let b = &options.alpha_binning;
    let mut counts = vec![0.0; b.bins];
    for &a in alpha {
        counts[b.bin_of(a)] += 1.0;
    }
    let mut achi2 = 0.0;
    for (k, &obs) in counts.iter().enumerate() {
        let lo = b.lower_edge(k);
        // ∫ over the bin of P(α), doubled for the folded half circle.
        let p = 2.0 * gl8().integrate(lo, lo + b.width(), |a| params.marginal_alpha(a, norm));
        let e = p * f.len() as f64;
        if e > 0.0 {
            achi2 += (obs - e).powi(2) / e;
        }
    }
    (goodness, achi2, b.bins.saturating_sub(1))
}

/// Joint fit on a contact set with `f_n = F_n/⟨F_n⟩` (so the target mean is 1).
pub fn fit_joint(set: &ContactSet, options: &JointFitOptions) -> Result<JointFit> {
    let f = set.normalised_f_n()?;
    let mut o = *options;
    if o.target_mean.is_none() {
        o.target_mean = Some(1.0);
    }
    fit_joint_slices(&f, set.alpha(), &o)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Joint parameters near the paper's saturated state.
    const TRUTH: JointParams = JointParams {
        nu: 0.3,
        b: 0.8,
        w: 0.35,
        delta: 1.8,
        a_b: 0.4,
        theta_b: 0.3,
    };

    #[test]
    fn gradient_matches_finite_differences() {
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(2);
        let (f, a) = crate::synthetic::sample_joint(&TRUTH, 800, &mut rng).unwrap();
        let obj = JointObjective {
            mean_ln_f: f.iter().map(|v| v.ln()).sum::<f64>() / f.len() as f64,
            cos2: a.iter().map(|x| (2.0 * x).cos()).collect(),
            sin2: a.iter().map(|x| (2.0 * x).sin()).collect(),
            f,
            target: 1.0,
            scratch: RefCell::new((Vec::new(), Vec::new())),
        };
        let x = vec![0.2, 2.0, -0.3, 0.2, 0.1];
        let mut g = vec![0.0; 5];
        obj.eval(&x, &mut g);
        let mut tmp = vec![0.0; 5];
        for k in 0..5 {
            let h = 1e-6;
            let mut xp = x.clone();
            let mut xm = x.clone();
            xp[k] += h;
            xm[k] -= h;
            let fd = (obj.eval(&xp, &mut tmp) - obj.eval(&xm, &mut tmp)) / (2.0 * h);
            assert!(
                (fd - g[k]).abs() < 1e-6 * (1.0 + g[k].abs()),
                "param {k}: {fd} vs {}",
                g[k]
            );
        }
        // The constraint holds: the model mean at the derived w is the target.
        let (p, _) = obj.params(&x);
        assert!((p.mean() - 1.0).abs() < 1e-9, "{}", p.mean());
    }

    /// Forces with a tail heavier than any δ > 1 allows (Weibull of shape
    /// 0.6, mean 1) drive δ to its bound; forces of the model with δ = 1.8
    /// do not.
    #[test]
    fn delta_at_its_bound_is_flagged() {
        use rand::Rng;
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(5);
        let n = 6000;
        let scale = 1.0 / 1.5046; // Γ(1 + 1/0.6) = 1.5046: mean 1
        let heavy: Vec<f64> = (0..n)
            .map(|_| scale * (-(1.0 - rng.random::<f64>()).ln()).powf(1.0 / 0.6))
            .collect();
        let alpha: Vec<f64> = (0..n)
            .map(|_| rng.random::<f64>() * std::f64::consts::PI)
            .collect();
        let fit = fit_joint_slices(&heavy, &alpha, &JointFitOptions::default()).unwrap();
        assert!(fit.delta_at_bound(), "δ = {}", fit.params.delta);
        let (f, a) = crate::synthetic::sample_joint(&TRUTH, n, &mut rng).unwrap();
        let fit = fit_joint_slices(&f, &a, &JointFitOptions::default()).unwrap();
        assert!(!fit.delta_at_bound(), "δ = {}", fit.params.delta);
    }
}
