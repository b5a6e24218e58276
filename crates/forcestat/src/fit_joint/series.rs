//! Fits across the states of a series (the stored states of one run).
//!
//! [`JointEstimator::SharedShape`] maximises the summed likelihood of every
//! state with `ν` and `δ` shared and `ρ_k = b_k/w_k`, `a_b,k`, `θ_b,k`
//! (and, through the first-moment constraint, `w_k`) per state:
//!
//! `min_{ν, δ} Σ_k min_{ρ_k, c_k, s_k} NLL_k(ν, ρ_k, δ, c_k, s_k)`.
//!
//! The inner fits are independent (run in parallel, summed in state
//! order, so the result does not depend on the thread count); the outer
//! gradient is `Σ_k ∂NLL_k/∂(ν, δ)` at the inner optima (the envelope
//! theorem). The covariance is the inverse of the full Hessian in the
//! `2 + 3K` coordinates (an arrow matrix assembled from the states' 5 × 5
//! blocks), or the cluster-robust sandwich with the clusters of every
//! state pooled by label: give the same label to the same region in every
//! state (e.g. a spatial block in the cell's fractional coordinates) and
//! the correlation of a region's contacts across neighbouring states is
//! counted too.
//!
//! [`StepScatter`] measures whether a series' values jump between
//! neighbouring states by more than their errors.

use super::covariance::{self, ErrorModel};
use super::objective::{DELTA, DIM, NU, RHO};
use super::{FitRecord, JointEstimator, JointFit, JointFitOptions, JointSample, Prepared};
use crate::error::{ForcestatError, Result};
use crate::optimize::{Objective, hessian, minimise_lbfgs};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::Mutex;

/// The per-state coordinates of the shared fit.
const LOCAL: [usize; 3] = [RHO, 3, 4];

/// Fits every state of a series with `estimator`: per state for the
/// per-state estimators, jointly for [`JointEstimator::SharedShape`].
///
/// ```
/// use forcestat::fit_joint::{fit_joint_series, JointEstimator, JointFitOptions, JointSample};
/// use forcestat::joint::JointParams;
/// use rand::SeedableRng;
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
/// let data: Vec<(Vec<f64>, Vec<f64>)> = [0.1, 0.3]
///     .iter()
///     .map(|&a_b| {
///         let p = JointParams { nu: 0.3, b: 0.8, w: 0.35, delta: 1.8, a_b, theta_b: 0.2 };
///         forcestat::synthetic::sample_joint(&p, 3000, &mut rng).unwrap()
///     })
///     .collect();
/// let states: Vec<JointSample> =
///     data.iter().map(|(f, a)| JointSample { f, alpha: a, clusters: None }).collect();
/// let fits = fit_joint_series(&states, JointEstimator::SharedShape, &JointFitOptions::default()).unwrap();
/// assert_eq!(fits[0].params.nu, fits[1].params.nu); // shared
/// assert!(fits[1].params.a_b > fits[0].params.a_b + 0.1);
/// ```
pub fn fit_joint_series(
    states: &[JointSample<'_>],
    estimator: JointEstimator,
    options: &JointFitOptions,
) -> Result<Vec<JointFit>> {
    estimator.validate()?;
    let prepared = states
        .iter()
        .enumerate()
        .map(|(k, s)| {
            Prepared::new(s, options).map_err(|e| ForcestatError::FitFailed {
                what: "joint fit of a series",
                message: format!("state {k}: {e}"),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    if estimator != JointEstimator::SharedShape || prepared.len() == 1 {
        return prepared
            .par_iter()
            .map(|p| super::fit_prepared(p, estimator, options))
            .collect();
    }
    shared_shape(prepared, options)
}

/// The outer problem over `(x_ν, x_δ)`; the inner optima are kept as the
/// next evaluation's starts.
struct Outer {
    states: Mutex<Vec<(Prepared, Vec<f64>)>>,
    total: f64,
    max_iters: u64,
    /// The inner fits' tolerance (tighter than the outer one: the outer
    /// gradient is exact only at the inner optima) …
    grad_tolerance: f64,
    /// … and the one they must meet to count as converged.
    converged_tolerance: f64,
}

impl Outer {
    /// Fits every state's local coordinates at shared `y`; returns the
    /// per-contact mean NLL over all states, its gradient in `y`, and
    /// whether every inner fit converged.
    fn solve(&self, y: &[f64]) -> (f64, [f64; 2], bool) {
        let mut states = self.states.lock().unwrap_or_else(|e| e.into_inner());
        let results: Vec<(f64, [f64; 2], bool)> = states
            .par_iter_mut()
            .map(|(prep, x)| {
                x[NU] = y[0];
                x[DELTA] = y[1];
                let r = super::objective::Restricted {
                    inner: &prep.obj,
                    free: LOCAL.to_vec(),
                    base: x.clone(),
                };
                let min = minimise_lbfgs(&r, r.restrict(x), self.max_iters, self.grad_tolerance);
                let mut g = vec![0.0; LOCAL.len()];
                r.eval(&min.x, &mut g);
                let converged =
                    g.iter().map(|v| v * v).sum::<f64>().sqrt() <= 10.0 * self.converged_tolerance;
                let opt = r.expand(&min.x);
                *x = opt;
                let mut g = vec![0.0; DIM];
                let cost = prep.obj.eval(x, &mut g);
                let n = prep.obj.len() as f64;
                (cost * n, [g[NU] * n, g[DELTA] * n], converged)
            })
            .collect();
        let mut cost = 0.0;
        let mut grad = [0.0; 2];
        let mut all = true;
        for (c, g, ok) in results {
            cost += c;
            grad[0] += g[0];
            grad[1] += g[1];
            all &= ok;
        }
        (
            cost / self.total,
            [grad[0] / self.total, grad[1] / self.total],
            all,
        )
    }
}

impl Objective for Outer {
    fn eval(&self, y: &[f64], grad: &mut [f64]) -> f64 {
        let (c, g, _) = self.solve(y);
        grad.copy_from_slice(&g);
        c
    }
}

/// Where state `k`'s internal coordinates sit among the `2 + 3K` global ones.
fn placement(k: usize) -> [usize; DIM] {
    [0, 2 + 3 * k, 1, 3 + 3 * k, 4 + 3 * k]
}

fn shared_shape(prepared: Vec<Prepared>, options: &JointFitOptions) -> Result<Vec<JointFit>> {
    // Start every state at its own free MLE, the shared start at the
    // contact-weighted mean of their (x_ν, x_δ).
    let starts: Vec<JointFit> = prepared
        .par_iter()
        .map(|p| super::fit_prepared(p, JointEstimator::Mle, options))
        .collect::<Result<_>>()?;
    let total: f64 = prepared.iter().map(|p| p.obj.len() as f64).sum();
    let mut y0 = [0.0; 2];
    for (p, s) in prepared.iter().zip(&starts) {
        let x = super::objective::internal(&s.params);
        let w = p.obj.len() as f64 / total;
        y0[0] += w * x[NU];
        y0[1] += w * x[DELTA];
    }
    let states = prepared
        .into_iter()
        .zip(&starts)
        .map(|(p, s)| (p, super::objective::internal(&s.params)))
        .collect();
    let outer = Outer {
        states: Mutex::new(states),
        total,
        max_iters: options.max_iters,
        grad_tolerance: 1e-2 * options.grad_tolerance,
        converged_tolerance: options.grad_tolerance,
    };
    let min = minimise_lbfgs(
        &outer,
        y0.to_vec(),
        options.max_iters,
        options.grad_tolerance,
    );
    let (_, _, inner_ok) = outer.solve(&min.x);
    let states = outer.states.into_inner().unwrap_or_else(|e| e.into_inner());
    let (cov, hess_cov) = series_covariance(&states, options.errors);
    let iterations = min.iterations;
    states
        .iter()
        .enumerate()
        .map(|(k, (prep, x))| {
            let place = placement(k);
            let block = |c: &[Vec<f64>]| -> Vec<Vec<f64>> {
                place
                    .iter()
                    .map(|&a| place.iter().map(|&b| c[a][b]).collect())
                    .collect()
            };
            super::finish(
                prep,
                FitRecord {
                    estimator: JointEstimator::SharedShape,
                    error_model: options.errors,
                    x: x.clone(),
                    cov: block(&cov),
                    hess_cov: block(&hess_cov),
                    iterations,
                    converged: min.converged && inner_ok,
                    termination: min.reason.clone(),
                },
                options,
            )
        })
        .collect()
}

/// The global covariances (chosen model, Hessian) of the shared fit.
fn series_covariance(
    states: &[(Prepared, Vec<f64>)],
    model: ErrorModel,
) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let dim = 2 + 3 * states.len();
    // Each state's total-NLL Hessian and (for the sandwich) its scores.
    type Block = (Vec<Vec<f64>>, Vec<[f64; DIM]>);
    let blocks: Vec<Block> = states
        .par_iter()
        .map(|(prep, x)| {
            let n = prep.obj.len() as f64;
            let h = hessian(&prep.obj, x);
            let h: Vec<Vec<f64>> = h
                .into_iter()
                .map(|r| r.into_iter().map(|v| v * n).collect())
                .collect();
            let scores = match model {
                ErrorModel::Sandwich => prep.obj.scores(x),
                ErrorModel::Hessian => Vec::new(),
            };
            (h, scores)
        })
        .collect();
    let mut h = vec![vec![0.0; dim]; dim];
    for (k, (hk, _)) in blocks.iter().enumerate() {
        let place = placement(k);
        for a in 0..DIM {
            for b in 0..DIM {
                h[place[a]][place[b]] += hk[a][b];
            }
        }
    }
    let hess = covariance::combine(&h, None);
    let chosen = match model {
        ErrorModel::Hessian => hess.clone(),
        ErrorModel::Sandwich => {
            let mut sums = BTreeMap::new();
            for (k, ((prep, _), (_, scores))) in states.iter().zip(&blocks).enumerate() {
                // Unlabelled contacts are their own clusters, distinct per state.
                covariance::cluster_sums(
                    scores,
                    prep.clusters(),
                    &placement(k),
                    dim,
                    &mut sums,
                    (k as u64 + 1) << 32,
                );
            }
            let j = covariance::meat(sums.into_values(), dim);
            covariance::combine(&h, j.as_deref())
        }
    };
    (chosen, hess)
}

/// How much a series jumps between neighbouring states compared with its
/// errors:
///
/// `r = rms(y_{k+1} − y_k) / (√2 · rms σ_k)`.
///
/// For independent estimates with honest errors `r = 1`; successive
/// states of one run share most of their contacts, so honest errors give
/// `r < 1`, and `r ≫ 1` means the estimator jumps by more than it admits.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepScatter {
    /// The ratio `r`.
    pub ratio: f64,
    /// `rms(y_{k+1} − y_k)`.
    pub rms_step: f64,
    /// `rms σ_k`.
    pub rms_error: f64,
    /// Number of steps (pairs of successive values).
    pub steps: usize,
}

impl StepScatter {
    /// The step scatter of `values` with standard errors `errors` (in
    /// order along the series); `None` with fewer than two values or a
    /// non-finite or non-positive error.
    ///
    /// ```
    /// use forcestat::fit_joint::StepScatter;
    /// let s = StepScatter::of(&[0.1, 0.3, 0.1], &[0.1, 0.1, 0.1]).unwrap();
    /// assert!((s.ratio - 0.2 / (2f64.sqrt() * 0.1)).abs() < 1e-12);
    /// ```
    pub fn of(values: &[f64], errors: &[f64]) -> Option<StepScatter> {
        if values.len() < 2
            || values.len() != errors.len()
            || values.iter().any(|v| !v.is_finite())
            || errors.iter().any(|e| !(e.is_finite() && *e > 0.0))
        {
            return None;
        }
        let steps = values.len() - 1;
        let rms_step = (values
            .windows(2)
            .map(|w| (w[1] - w[0]).powi(2))
            .sum::<f64>()
            / steps as f64)
            .sqrt();
        let rms_error = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
        Some(StepScatter {
            ratio: rms_step / (std::f64::consts::SQRT_2 * rms_error),
            rms_step,
            rms_error,
            steps,
        })
    }
}
