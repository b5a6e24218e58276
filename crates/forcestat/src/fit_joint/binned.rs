//! Weighted least squares on the binned joint histogram, the estimator of
//! many force-distribution studies of the paper's time:
//!
//! `χ²(x) = Σ_{cells, n_km > 0} (P̂_km − P̄_km(x))²/σ_km²`,
//!
//! with `P̂_km = n_km/(2 n Δf Δα)` the density over the full circle of
//! force bin `m` and angular bin `k` (the factor ½: folding onto `[0, π)`),
//! `σ_km = √(n_km(1 − n_km/n))/(2 n Δf Δα)` its multinomial error, and
//! `P̄_km` the model averaged over the cell (4 × 4 Gauss–Legendre, with
//! the analytic gradient of the likelihood's `ln P` at the nodes). Empty
//! cells are left out, as in a fit to a plotted histogram. The constraints
//! are the same as the likelihood's (`w` from the first moment).
//!
//! Its errors are `(½ ∂²χ²)⁻¹`, scaled by `χ²/dof` when that exceeds 1
//! (the model does not describe the cells to their multinomial errors):
//! [`super::ErrorModel::Hessian`] in the result.

use super::objective::{DIM, JointObjective};
use super::{ErrorModel, FitRecord, JointEstimator, JointFit, JointFitOptions, Prepared};
use crate::error::Result;
use crate::histogram::AngularBinning;
use crate::optimize::{Objective, minimise};
use crate::quadrature::GaussLegendre;
use serde::{Deserialize, Serialize};

/// The force bins of the binned estimator.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BinnedOptions {
    /// Linear force bins on `[0, f_max)`. Default 25.
    pub force_bins: usize,
    /// Upper edge, in units of the imposed mean. Default 5.
    pub f_max: f64,
}

impl Default for BinnedOptions {
    fn default() -> Self {
        BinnedOptions {
            force_bins: 25,
            f_max: 5.0,
        }
    }
}

/// A non-empty cell: its measured density and error, and its area.
struct Cell {
    density: f64,
    sigma: f64,
    area: f64,
}

/// `χ²` of the cells. The model's cell masses are Gauss–Legendre sums over
/// nodes inside the cells, evaluated as the "contacts" of a
/// [`JointObjective`], whose `ℓ = −ln P` and `∂ℓ/∂x` give the masses and
/// their gradients analytically.
struct Chi2 {
    nodes: JointObjective,
    /// Quadrature weight and cell of every node.
    weights: Vec<(f64, usize)>,
    cells: Vec<Cell>,
}

impl Chi2 {
    /// `χ²` and its gradient at internal coordinates `x`.
    fn chi2(&self, x: &[f64], grad: &mut [f64]) -> f64 {
        let (l, g) = self.nodes.per_contact(x);
        let mut mass = vec![0.0; self.cells.len()];
        let mut dmass = vec![[0.0; DIM]; self.cells.len()];
        for (i, &(wt, c)) in self.weights.iter().enumerate() {
            let p = wt * (-l[i]).exp();
            mass[c] += p;
            for k in 0..DIM {
                dmass[c][k] -= p * g[i][k];
            }
        }
        grad.iter_mut().for_each(|v| *v = 0.0);
        let mut s = 0.0;
        for (c, cell) in self.cells.iter().enumerate() {
            let r = (cell.density - mass[c] / cell.area) / cell.sigma;
            s += r * r;
            for k in 0..DIM {
                grad[k] -= 2.0 * r * dmass[c][k] / (cell.area * cell.sigma);
            }
        }
        s
    }
}

impl Objective for Chi2 {
    /// `χ²/(2 cells)` and its gradient.
    fn eval(&self, x: &[f64], grad: &mut [f64]) -> f64 {
        let scale = 0.5 / self.cells.len() as f64;
        let c = self.chi2(x, grad);
        grad.iter_mut().for_each(|v| *v *= scale);
        scale * c
    }
}

/// The non-empty cells of the contacts' joint histogram and their
/// quadrature nodes.
fn chi2(prep: &Prepared, binning: &AngularBinning, opt: &BinnedOptions) -> Result<Chi2> {
    let obj = &prep.obj;
    let f_max = opt.f_max * obj.target;
    let bins = opt.force_bins.max(1);
    let df = f_max / bins as f64;
    let mut counts = vec![0u64; bins * binning.bins];
    for (f, a) in obj.f.iter().zip(&prep.alpha) {
        let m = (f / df) as usize;
        if m < bins {
            counts[binning.bin_of(*a) * bins + m] += 1;
        }
    }
    let n = obj.len() as f64;
    let da = binning.width();
    let norm = 2.0 * n * df * da;
    let gl = GaussLegendre::new(4)?;
    let mut cells = Vec::new();
    let (mut nf, mut na, mut weights) = (Vec::new(), Vec::new(), Vec::new());
    for (i, &count) in counts.iter().enumerate().filter(|(_, c)| **c > 0) {
        let (k, m) = (i / bins, i % bins);
        let lo = binning.lower_edge(k);
        let c = count as f64;
        for (a, wa) in gl.mapped(lo, lo + da) {
            for (f, wf) in gl.mapped(m as f64 * df, (m + 1) as f64 * df) {
                nf.push(f);
                na.push(a);
                weights.push((wa * wf, cells.len()));
            }
        }
        cells.push(Cell {
            density: c / norm,
            sigma: (c * (1.0 - c / n)).sqrt() / norm,
            area: df * da,
        });
    }
    Ok(Chi2 {
        nodes: JointObjective::new(nf, &na, obj.target),
        weights,
        cells,
    })
}

/// The binned least-squares fit, started from [`JointFitOptions::initial`]
/// or else from the free MLE.
pub(crate) fn fit(prep: &Prepared, options: &JointFitOptions) -> Result<JointFit> {
    let (start, start_iterations) = match options.initial {
        Some(p) => {
            p.validate()?;
            (p, 0)
        }
        None => {
            let mle = super::fit_prepared(prep, JointEstimator::Mle, options)?;
            (mle.params, mle.iterations)
        }
    };
    let chi2 = chi2(prep, &options.alpha_binning, &options.binned)?;
    let x0 = super::objective::internal(&start);
    let min = minimise(&chi2, x0, options.max_iters, options.grad_tolerance);
    let total = super::covariance::total_hessian(&chi2, &min.x, chi2.cells.len());
    let mut cov = super::covariance::combine(&total, None);
    let chi2_min = chi2.chi2(&min.x, &mut [0.0; DIM]);
    let dof = chi2.cells.len().saturating_sub(DIM).max(1);
    let birge = (chi2_min / dof as f64).max(1.0);
    for r in &mut cov {
        for v in r {
            *v *= birge;
        }
    }
    super::finish(
        prep,
        FitRecord {
            estimator: JointEstimator::BinnedLeastSquares,
            error_model: ErrorModel::Hessian,
            hess_cov: cov.clone(),
            cov,
            x: min.x,
            iterations: min.iterations + start_iterations,
            converged: min.converged,
            termination: format!("{} (χ²/dof = {:.3})", min.reason, chi2_min / dof as f64),
        },
        options,
    )
}
