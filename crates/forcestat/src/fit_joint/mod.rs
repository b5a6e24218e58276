//! Fits of the joint model [`JointParams`] with the paper's two
//! constraints, `∬ P = 1` (numerical `N`) and `∬ f P = target` (default:
//! the sample mean, 1 for normalised forces), by several estimators
//! ([`JointEstimator`]).
//!
//! The first-moment constraint is imposed exactly by scale invariance: the
//! family maps to itself under `f → λf, b → λb, w → λw`, so with
//! `ρ = b/w` fixed the model mean is proportional to `w`. The optimisers
//! work on `x = (ln(1+ν), ρ, ln(δ−1), a_b cos 2θ_b, a_b sin 2θ_b)` and `w`
//! follows from the constraint, `w = target/m̂(x)`, with `m̂` the mean at
//! `w = 1`. That leaves the paper's 4 free shape parameters plus the phase.
//! The likelihood's gradient is analytic (including `∂w/∂x` through the
//! constraint).
//!
//! ## Why several estimators
//!
//! The unbinned maximum-likelihood fit with every parameter free
//! ([`JointEstimator::Mle`]) is the efficient estimator if the model is
//! true, but on sheared packings `ν`, `b`, `w`, `δ` and `a_b` are nearly
//! degenerate: the likelihood has a long, flat valley in which a small
//! change of the contacts moves the optimum far (docs/ab-estimators.md
//! measures it). Its a_b then jumps between neighbouring states by many
//! times its error. The other estimators remove the valley by sharing or
//! fixing the shape (`ν`, `δ`) or change the weighting:
//!
//! | estimator | free per state | notes |
//! |---|---|---|
//! | [`Mle`](JointEstimator::Mle) | ν, ρ, δ, a_b, θ_b | unbinned, efficient for a true model |
//! | [`FixedDelta`](JointEstimator::FixedDelta) | ν, ρ, a_b, θ_b | δ given (e.g. 2, the Gaussian tail of Tighe et al.) |
//! | [`BinnedLeastSquares`](JointEstimator::BinnedLeastSquares) | ν, ρ, δ, a_b, θ_b | χ² on the binned `P(f, α)` with multinomial σ |
//! | [`SharedShape`](JointEstimator::SharedShape) | ρ, a_b, θ_b | ν and δ shared by every state of a series ([`fit_joint_series`]) |
//!
//! Errors are robust by default ([`ErrorModel::Sandwich`]): with spatial
//! blocks as clusters ([`JointSample::clusters`]) they count the
//! correlation of neighbouring contacts; [`JointFit::hessian_errors`] keeps
//! the model-based errors beside them.

mod binned;
mod covariance;
mod objective;
mod profile;
mod series;

pub use binned::BinnedOptions;
pub use covariance::{ErrorModel, correlation};
pub use profile::{ProfilePoint, profile_a_b};
pub use series::{StepScatter, fit_joint_series};

use crate::error::{ForcestatError, Result};
use crate::goodness::{GoodnessOfFit, chi2_equal_count, kolmogorov_p_value, ks_distance};
use crate::histogram::AngularBinning;
use crate::joint::{ImpliedAnisotropies, JointParams};
use crate::optimize::{Objective, minimise};
use crate::quadrature::gl8;
use crate::sample::{ContactSet, fold_angle};
use objective::{DELTA, DIM, JointObjective, Restricted, internal};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Which estimator fits the joint model (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum JointEstimator {
    /// Unbinned maximum likelihood, every parameter free.
    #[default]
    Mle,
    /// Unbinned maximum likelihood with the stretching exponent fixed
    /// (`δ > 1`).
    FixedDelta {
        /// The fixed `δ`.
        delta: f64,
    },
    /// Weighted least squares on the binned joint histogram
    /// ([`BinnedOptions`]), `χ² = Σ_cells (P̂ − P)²/σ²` over non-empty cells.
    BinnedLeastSquares,
    /// Unbinned maximum likelihood over the states of a series with `ν`
    /// and `δ` shared by all of them and `ρ = b/w`, `a_b`, `θ_b` per state
    /// ([`fit_joint_series`]); on a single state it is [`JointEstimator::Mle`].
    SharedShape,
}

impl JointEstimator {
    /// Every estimator, with `δ = 2` for the fixed-δ one.
    pub const ALL: [JointEstimator; 4] = [
        JointEstimator::Mle,
        JointEstimator::FixedDelta { delta: 2.0 },
        JointEstimator::BinnedLeastSquares,
        JointEstimator::SharedShape,
    ];

    /// Checks the estimator's own parameter (`δ` finite and > 1).
    pub fn validate(&self) -> Result<()> {
        match *self {
            JointEstimator::FixedDelta { delta } if !(delta.is_finite() && delta > 1.0) => {
                Err(ForcestatError::InvalidParameter {
                    name: "delta",
                    value: delta,
                    reason: "a fixed δ must be finite and > 1 (the fit's parametrisation δ = 1 + e^d)",
                })
            }
            _ => Ok(()),
        }
    }
}

impl fmt::Display for JointEstimator {
    /// The names [`FromStr`] reads: `mle`, `fixed-delta=2`, `binned-lsq`,
    /// `shared-shape`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            JointEstimator::Mle => write!(f, "mle"),
            JointEstimator::FixedDelta { delta } => write!(f, "fixed-delta={delta}"),
            JointEstimator::BinnedLeastSquares => write!(f, "binned-lsq"),
            JointEstimator::SharedShape => write!(f, "shared-shape"),
        }
    }
}

impl FromStr for JointEstimator {
    type Err = ForcestatError;

    /// ```
    /// use forcestat::fit_joint::JointEstimator;
    /// assert_eq!("fixed-delta=1.8".parse::<JointEstimator>().unwrap(), JointEstimator::FixedDelta { delta: 1.8 });
    /// assert_eq!("shared-shape".parse::<JointEstimator>().unwrap().to_string(), "shared-shape");
    /// assert!("fixed-delta=0.5".parse::<JointEstimator>().is_err());
    /// ```
    fn from_str(s: &str) -> Result<Self> {
        let bad = || ForcestatError::Parse {
            what: "joint estimator",
            message: format!(
                "unknown estimator {s:?}: expected mle, fixed-delta=<δ>, binned-lsq or shared-shape"
            ),
        };
        let e = match s.trim() {
            "mle" => JointEstimator::Mle,
            "binned-lsq" => JointEstimator::BinnedLeastSquares,
            "shared-shape" => JointEstimator::SharedShape,
            other => {
                let d = other.strip_prefix("fixed-delta=").ok_or_else(bad)?;
                JointEstimator::FixedDelta {
                    delta: d.trim().parse().map_err(|_| bad())?,
                }
            }
        };
        e.validate()?;
        Ok(e)
    }
}

/// Options of the joint fit.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointFitOptions {
    /// Maximum L-BFGS iterations. Default 300.
    pub max_iters: u64,
    /// Gradient-norm tolerance on the per-sample NLL. Default 1e-6.
    pub grad_tolerance: f64,
    /// Required model mean `∬ f P`; `None` uses the sample mean. Default `None`.
    pub target_mean: Option<f64>,
    /// Start point; `None` tries a few generic guesses (the binned
    /// estimator starts from the free MLE). Default `None`.
    pub initial: Option<JointParams>,
    /// Angular binning of the α-marginal χ² (and of the binned
    /// estimator). Default 12 bins.
    pub alpha_binning: AngularBinning,
    /// Equal-count bins of the f-marginal χ². Default 20.
    pub chi2_bins: usize,
    /// How [`JointFit::errors`] are computed. Default
    /// [`ErrorModel::Sandwich`].
    pub errors: ErrorModel,
    /// The force bins of [`JointEstimator::BinnedLeastSquares`].
    pub binned: BinnedOptions,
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
            errors: ErrorModel::default(),
            binned: BinnedOptions::default(),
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

/// The contacts of one state for a joint fit: forces (normalise first),
/// orientations, and optionally each contact's cluster (e.g. the spatial
/// block it lies in) for the cluster-robust errors.
#[derive(Clone, Copy, Debug)]
pub struct JointSample<'a> {
    /// Forces.
    pub f: &'a [f64],
    /// Orientations (any range; folded into [0, π)).
    pub alpha: &'a [f64],
    /// Cluster of every contact; `None`: every contact its own cluster.
    pub clusters: Option<&'a [u32]>,
}

/// Result of the joint fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointFit {
    /// Fitted parameters (`a_b ≥ 0`, `θ_b` the direction of largest `b`).
    pub params: JointParams,
    /// Standard errors (by [`JointFit::error_model`]).
    pub errors: JointErrors,
    /// Covariance of `(ν, b, w, δ, a_b, θ_b)` (rank ≤ 5: `w` is
    /// constrained; fixed or shared parameters add their own zeros or
    /// correlations).
    pub covariance: Vec<Vec<f64>>,
    /// The model-based (inverse Hessian) errors, for comparison.
    #[serde(default = "nan_errors")]
    pub hessian_errors: JointErrors,
    /// The estimator that made the fit.
    #[serde(default = "mle")]
    pub estimator: JointEstimator,
    /// How [`JointFit::errors`] were computed.
    #[serde(default)]
    pub error_model: ErrorModel,
    /// Normalisation `N`.
    pub norm: f64,
    /// The imposed mean.
    pub target_mean: f64,
    /// Positive samples used.
    pub n: usize,
    /// Samples with `f ≤ 0` left out.
    pub excluded_non_positive: usize,
    /// Total negative log-likelihood of the contacts (for every estimator,
    /// whatever it minimised).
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

fn nan_errors() -> JointErrors {
    JointErrors::from_covariance(&vec![vec![f64::NAN; 6]; 6])
}

fn mle() -> JointEstimator {
    JointEstimator::Mle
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

    /// The correlation matrix of `(ν, b, w, δ, a_b, θ_b)`.
    pub fn correlation(&self) -> Vec<Vec<f64>> {
        correlation(&self.covariance)
    }
}

/// The contacts of a fit after the checks: the objective (positive forces),
/// their folded orientations and clusters, and what was left out.
pub(crate) struct Prepared {
    pub(crate) obj: JointObjective,
    pub(crate) alpha: Vec<f64>,
    pub(crate) clusters: Option<Vec<u32>>,
    pub(crate) excluded: usize,
}

impl Prepared {
    /// Checks a sample and keeps its contacts with f > 0 (at least 100).
    pub(crate) fn new(sample: &JointSample<'_>, options: &JointFitOptions) -> Result<Prepared> {
        let (f, alpha) = (sample.f, sample.alpha);
        if f.len() != alpha.len() {
            return Err(ForcestatError::LengthMismatch {
                field: "alpha",
                expected: f.len(),
                got: alpha.len(),
            });
        }
        if let Some(c) = sample.clusters
            && c.len() != f.len()
        {
            return Err(ForcestatError::LengthMismatch {
                field: "clusters",
                expected: f.len(),
                got: c.len(),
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
        let sample_mean = fv.iter().sum::<f64>() / fv.len() as f64;
        let target = options.target_mean.unwrap_or(sample_mean);
        if !(target.is_finite() && target > 0.0) {
            return Err(ForcestatError::InvalidParameter {
                name: "target_mean",
                value: target,
                reason: "must be finite and > 0",
            });
        }
        Ok(Prepared {
            obj: JointObjective::new(fv, &av, target),
            clusters: sample
                .clusters
                .map(|c| keep.iter().map(|&i| c[i]).collect()),
            alpha: av,
            excluded: f.len() - keep.len(),
        })
    }

    /// Clusters as a slice.
    pub(crate) fn clusters(&self) -> Option<&[u32]> {
        self.clusters.as_deref()
    }
}

/// The free internal coordinates of a per-state estimator.
fn free_coordinates(estimator: JointEstimator) -> Vec<usize> {
    match estimator {
        JointEstimator::FixedDelta { .. } => vec![0, 1, 3, 4],
        _ => (0..DIM).collect(),
    }
}

/// The optimiser's start: the user's initial parameters, or the best (by
/// likelihood) of four spread-out points in the internal coordinates,
/// with `fixed` coordinates overwritten.
fn starting_point(
    obj: &JointObjective,
    options: &JointFitOptions,
    fixed: &[(usize, f64)],
) -> Result<Vec<f64>> {
    let mut starts: Vec<Vec<f64>> = match options.initial {
        Some(p) => {
            p.validate()?;
            vec![internal(&p)]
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
    for s in &mut starts {
        for &(k, v) in fixed {
            s[k] = v;
        }
    }
    let mut g = vec![0.0; DIM];
    let costs: Vec<f64> = starts.iter().map(|s| obj.eval(s, &mut g)).collect();
    let best = (0..starts.len())
        .min_by(|&a, &b| costs[a].total_cmp(&costs[b]))
        .unwrap_or(0);
    Ok(starts.swap_remove(best))
}

/// Maximum likelihood over the `free` coordinates from `x0` (the others
/// held at their value in `x0`): the optimum's full coordinates and the
/// optimiser's record.
pub(crate) fn maximise_likelihood(
    obj: &JointObjective,
    free: &[usize],
    x0: Vec<f64>,
    max_iters: u64,
    grad_tolerance: f64,
) -> (Vec<f64>, crate::optimize::Minimum) {
    let r = Restricted {
        inner: obj,
        free: free.to_vec(),
        base: x0,
    };
    let min = minimise(&r, r.restrict(&r.base), max_iters, grad_tolerance);
    (r.expand(&min.x), min)
}

/// The covariances (chosen model, Hessian) of an unbinned fit at `x` with
/// the `free` coordinates, in the internal coordinates.
fn likelihood_covariances(
    prep: &Prepared,
    x: &[f64],
    free: &[usize],
    model: ErrorModel,
) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let r = Restricted {
        inner: &prep.obj,
        free: free.to_vec(),
        base: x.to_vec(),
    };
    covariance::fit_covariances(
        &r,
        &r.restrict(x),
        free,
        prep.obj.len(),
        || prep.obj.scores(x),
        prep.clusters(),
        model,
    )
}

/// What every estimator's result is made of.
pub(crate) struct FitRecord {
    pub(crate) estimator: JointEstimator,
    pub(crate) error_model: ErrorModel,
    pub(crate) x: Vec<f64>,
    pub(crate) cov: Vec<Vec<f64>>,
    pub(crate) hess_cov: Vec<Vec<f64>>,
    pub(crate) iterations: u64,
    pub(crate) converged: bool,
    pub(crate) termination: String,
}

/// The fit result at the internal optimum `rec.x`.
pub(crate) fn finish(
    prep: &Prepared,
    rec: FitRecord,
    options: &JointFitOptions,
) -> Result<JointFit> {
    let obj = &prep.obj;
    let params = obj.params(&rec.x);
    params.validate().map_err(|e| ForcestatError::FitFailed {
        what: "joint fit",
        message: format!("optimiser left the admissible region: {e}"),
    })?;
    let cov = covariance::natural_covariance(obj, &rec.x, &rec.cov);
    let hess = covariance::natural_covariance(obj, &rec.x, &rec.hess_cov);
    let norm = params.norm();
    let (goodness, alpha_chi2, alpha_dof) =
        joint_goodness(&params, norm, &obj.f, &prep.alpha, options);
    let mut g = vec![0.0; DIM];
    let n = obj.len();
    Ok(JointFit {
        params,
        errors: JointErrors::from_covariance(&cov),
        covariance: cov,
        hessian_errors: JointErrors::from_covariance(&hess),
        estimator: rec.estimator,
        error_model: rec.error_model,
        norm,
        target_mean: obj.target,
        n,
        excluded_non_positive: prep.excluded,
        neg_log_likelihood: obj.eval(&rec.x, &mut g) * n as f64,
        iterations: rec.iterations,
        converged: rec.converged,
        termination: rec.termination,
        goodness,
        alpha_chi2,
        alpha_dof,
        implied: params.implied_anisotropies()?,
    })
}

/// One state's fit by a per-state estimator ([`JointEstimator::SharedShape`]
/// is the free MLE here).
pub(crate) fn fit_prepared(
    prep: &Prepared,
    estimator: JointEstimator,
    options: &JointFitOptions,
) -> Result<JointFit> {
    estimator.validate()?;
    if estimator == JointEstimator::BinnedLeastSquares {
        return binned::fit(prep, options);
    }
    let fixed: Vec<(usize, f64)> = match estimator {
        JointEstimator::FixedDelta { delta } => vec![(DELTA, (delta - 1.0).ln())],
        _ => Vec::new(),
    };
    let free = free_coordinates(estimator);
    let x0 = starting_point(&prep.obj, options, &fixed)?;
    let (x, min) = maximise_likelihood(
        &prep.obj,
        &free,
        x0,
        options.max_iters,
        options.grad_tolerance,
    );
    let (cov, hess_cov) = likelihood_covariances(prep, &x, &free, options.errors);
    finish(
        prep,
        FitRecord {
            estimator: match estimator {
                JointEstimator::SharedShape => JointEstimator::Mle,
                e => e,
            },
            error_model: options.errors,
            x,
            cov,
            hess_cov,
            iterations: min.iterations,
            converged: min.converged,
            termination: min.reason,
        },
        options,
    )
}

/// Fits one state's contacts with `estimator` (a series estimator,
/// [`JointEstimator::SharedShape`], fits a series of one: the free MLE).
///
/// ```
/// use forcestat::fit_joint::{fit_joint_sample, JointEstimator, JointFitOptions, JointSample};
/// use forcestat::joint::JointParams;
/// use rand::SeedableRng;
/// let truth = JointParams { nu: 0.3, b: 0.8, w: 0.35, delta: 2.0, a_b: 0.3, theta_b: 0.4 };
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
/// let (f, alpha) = forcestat::synthetic::sample_joint(&truth, 5000, &mut rng).unwrap();
/// let sample = JointSample { f: &f, alpha: &alpha, clusters: None };
/// let opt = JointFitOptions { target_mean: Some(truth.mean()), ..Default::default() };
/// let fit = fit_joint_sample(&sample, JointEstimator::FixedDelta { delta: 2.0 }, &opt).unwrap();
/// assert_eq!(fit.params.delta, 2.0);
/// assert!((fit.params.a_b - 0.3).abs() < 4.0 * fit.errors.a_b);
/// ```
pub fn fit_joint_sample(
    sample: &JointSample<'_>,
    estimator: JointEstimator,
    options: &JointFitOptions,
) -> Result<JointFit> {
    fit_prepared(&Prepared::new(sample, options)?, estimator, options)
}

/// Fits the joint model to forces `f` (normalise first) and orientations
/// `alpha` by the free unbinned MLE ([`JointEstimator::Mle`]).
pub fn fit_joint_slices(f: &[f64], alpha: &[f64], options: &JointFitOptions) -> Result<JointFit> {
    fit_joint_sample(
        &JointSample {
            f,
            alpha,
            clusters: None,
        },
        JointEstimator::Mle,
        options,
    )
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

/// Joint fit (free MLE) on a contact set with `f_n = F_n/⟨F_n⟩` (so the
/// target mean is 1).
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
    use super::objective::tests::TRUTH;
    use super::*;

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

    #[test]
    fn estimator_names_round_trip() {
        for e in JointEstimator::ALL {
            assert_eq!(e.to_string().parse::<JointEstimator>().unwrap(), e);
        }
        let err = "fixed-delta=abc".parse::<JointEstimator>().unwrap_err();
        assert!(err.to_string().contains("fixed-delta"), "{err}");
    }
}
