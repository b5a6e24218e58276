//! The profile likelihood of `a_b`: at each `a_b` of a grid, the negative
//! log-likelihood minimised over the other parameters that the fit left
//! free (the phase `θ_b` included),
//!
//! `Δ(a_b) = min_{ν, ρ, δ, θ_b} NLL(…, a_b) − NLL(fit)`.
//!
//! For a well-determined `a_b`, `Δ ≈ (a_b − â_b)²/(2σ²)` with the
//! model-based σ ([`super::JointFit::hessian_errors`]); a flat or
//! double-welled profile shows the degeneracy that makes a fit's `a_b`
//! jump between neighbouring states.

use super::objective::{DELTA, DIM, JointObjective, NU, internal};
use super::{JointEstimator, JointFit, JointFitOptions, JointSample, Prepared};
use crate::error::{ForcestatError, Result};
use crate::joint::JointParams;
use crate::optimize::{Objective, minimise};
use serde::{Deserialize, Serialize};

/// One point of a profile.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProfilePoint {
    /// The fixed `a_b`.
    pub a_b: f64,
    /// Total negative log-likelihood above the fit's.
    pub delta_nll: f64,
    /// The other parameters at the profile's minimum.
    pub params: JointParams,
}

/// The likelihood over `(x0, x1, x2, φ)` with `(c, s) = a(cos φ, sin φ)`
/// and the coordinates in `fixed` held.
struct FixedAmplitude<'a> {
    obj: &'a JointObjective,
    a: f64,
    free: Vec<usize>,
    base: Vec<f64>,
}

impl FixedAmplitude<'_> {
    /// The full internal coordinates of `y` (free shape coordinates, then φ).
    fn expand(&self, y: &[f64]) -> Vec<f64> {
        let mut x = self.base.clone();
        for (&k, &v) in self.free.iter().zip(y) {
            x[k] = v;
        }
        let phi = y[self.free.len()];
        x[3] = self.a * phi.cos();
        x[4] = self.a * phi.sin();
        x
    }
}

impl Objective for FixedAmplitude<'_> {
    fn eval(&self, y: &[f64], grad: &mut [f64]) -> f64 {
        let x = self.expand(y);
        let mut g = vec![0.0; DIM];
        let cost = self.obj.eval(&x, &mut g);
        for (out, &k) in grad.iter_mut().zip(&self.free) {
            *out = g[k];
        }
        let phi = y[self.free.len()];
        grad[self.free.len()] = self.a * (-phi.sin() * g[3] + phi.cos() * g[4]);
        cost
    }
}

/// The profile likelihood of `a_b` around `fit` on the contacts of
/// `sample` (those the fit used), at every `a_b` of `grid` (each ≥ 0).
/// The parameters that `fit`'s estimator held (δ for
/// [`JointEstimator::FixedDelta`]; ν and δ for a state of a
/// [`JointEstimator::SharedShape`] series) stay at the fit's values.
///
/// ```
/// use forcestat::fit_joint::{fit_joint_sample, profile_a_b, JointEstimator, JointFitOptions, JointSample};
/// use forcestat::joint::JointParams;
/// use rand::SeedableRng;
/// let truth = JointParams { nu: 0.3, b: 0.8, w: 0.35, delta: 2.0, a_b: 0.3, theta_b: 0.4 };
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
/// let (f, alpha) = forcestat::synthetic::sample_joint(&truth, 4000, &mut rng).unwrap();
/// let s = JointSample { f: &f, alpha: &alpha, clusters: None };
/// let opt = JointFitOptions { target_mean: Some(truth.mean()), ..Default::default() };
/// let fit = fit_joint_sample(&s, JointEstimator::FixedDelta { delta: 2.0 }, &opt).unwrap();
/// let sigma = fit.hessian_errors.a_b;
/// let prof = profile_a_b(&s, &fit, &[fit.params.a_b, fit.params.a_b + sigma], &opt).unwrap();
/// assert!(prof[0].delta_nll.abs() < 1e-6);
/// assert!((prof[1].delta_nll - 0.5).abs() < 0.1); // quadratic near the optimum
/// ```
pub fn profile_a_b(
    sample: &JointSample<'_>,
    fit: &JointFit,
    grid: &[f64],
    options: &JointFitOptions,
) -> Result<Vec<ProfilePoint>> {
    let mut opt = *options;
    opt.target_mean = Some(fit.target_mean);
    let prep = Prepared::new(sample, &opt)?;
    let held: Vec<usize> = match fit.estimator {
        JointEstimator::Mle => vec![],
        JointEstimator::FixedDelta { .. } => vec![DELTA],
        JointEstimator::SharedShape => vec![NU, DELTA],
        JointEstimator::BinnedLeastSquares => {
            return Err(ForcestatError::FitFailed {
                what: "profile likelihood",
                message: "a binned least-squares fit has no likelihood to profile".into(),
            });
        }
    };
    let free: Vec<usize> = (0..3).filter(|k| !held.contains(k)).collect();
    let x_fit = internal(&fit.params);
    let mut g = vec![0.0; DIM];
    let base_nll = prep.obj.eval(&x_fit, &mut g) * prep.obj.len() as f64;
    let phi0 = 2.0 * fit.params.theta_b;
    grid.iter()
        .map(|&a| {
            if !(a.is_finite() && a >= 0.0) {
                return Err(ForcestatError::InvalidParameter {
                    name: "a_b",
                    value: a,
                    reason: "profile points must be finite and ≥ 0",
                });
            }
            let p = FixedAmplitude {
                obj: &prep.obj,
                a,
                free: free.clone(),
                base: x_fit.clone(),
            };
            let mut y0: Vec<f64> = free.iter().map(|&k| x_fit[k]).collect();
            y0.push(phi0);
            let min = minimise(&p, y0, opt.max_iters, opt.grad_tolerance);
            let x = p.expand(&min.x);
            Ok(ProfilePoint {
                a_b: a,
                delta_nll: p.obj.eval(&x, &mut [0.0; DIM]) * prep.obj.len() as f64 - base_nll,
                params: prep.obj.params(&x),
            })
        })
        .collect()
}
