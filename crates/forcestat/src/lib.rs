//! # forcestat: contact-force statistics of granular packings
//!
//! Statistics of *plain contact samples* `(F_n, f_t, α[, l])`, independent of
//! any DEM type, so simulation output and experimental (photoelastic) data go
//! through the same code. It implements the analysis of Boberski, Shaebani &
//! Wolf, "Anisotropy of force distributions in sheared soft particle systems"
//! (arXiv:1409.7804), with the corrections listed below.
//!
//! ## Conventions
//!
//! * Contact normal `n = (cos α, sin α)`, tangent `t = ẑ × n = (−sin α, cos α)`;
//!   `f_t` is signed along `t`; the force on particle i is `F = F_n n + f_t t`.
//!   Stress `σ_ab = (1/A) Σ F_a l_b`, compression positive.
//! * `α` is folded into `[0, π)` (a contact seen from the other particle has
//!   `α + π`). Densities in `α` ([`angle_histogram`](histogram::angle_histogram), [`joint_histogram`](histogram::joint_histogram),
//!   [`JointParams::marginal_alpha`](joint::JointParams::marginal_alpha)) are nonetheless normalised over the full
//!   circle `[0, 2π)` like the paper: that is the factor `1/2` in them
//!   (isotropic `P(α) = 1/(2π)`).
//! * Forces are normalised by the mean of the state: `f_n = F_n/⟨F_n⟩`,
//!   `f̃_t = |f_t|/⟨|f_t|⟩`.
//! * Every anisotropy is reported as **(amplitude ≥ 0, phase)**, the phase
//!   being the direction of the maximum in `[0, π)` ([`Harmonic`](anisotropy::Harmonic)); signed
//!   values about any axis come from [`Harmonic::signed_along`](anisotropy::Harmonic::signed_along) or from the
//!   tensor method in the principal stress frame ([`tensor_anisotropies`](anisotropy::tensor_anisotropies)).
//!
//! ## The paper's sign conflicts and what forcestat does
//!
//! * Eq. 1 puts the maxima of `P(α)`, `f̄_n(α)` at `α = 0` with positive
//!   anisotropies, while Eq. 5, `b(α) = b[1 − a_b cos 2α]` with a peak "in the
//!   direction of compression", puts the peak at 90°. forcestat fits free
//!   phases: `b(α) = b[1 + a_b cos 2(α − θ_b)]`, `θ_b` the direction of
//!   largest `b` (the paper's form is recovered with `α` measured from
//!   `θ_b + π/2`).
//! * `f̄_t = a_t sin 2α` lacks Radjai's minus sign; forcestat uses
//!   `f̄_t = −⟨F_n⟩ a_t sin 2(α − θ_t)` and the signed tensor method, so that
//!   `τ/p ≈ (a + a_n + a_t)/2` ([`stress_ratio_check`](anisotropy::stress_ratio_check)).
//! * The paper's constraints `∬P = 1`, `∬fP = 1` hold for the joint fit only
//!   ([`fit_joint()`](fit_joint::fit_joint) imposes both exactly); per-bin fits ([`fit_angular_bins`](fit_bin::fit_angular_bins))
//!   are normalised but keep their own mean `f̄_n(α)`.
//! * Eq. 7 (Bessel I₀) drops a term `exp(−C cos² 2α)`, `C = a_b²b²/(4w²)`,
//!   that is not small; [`BesselForm`](bessel::BesselForm) gives the paper's form, the exact
//!   series and the numerical integral side by side.
//!
//! ## Estimators
//!
//! | quantity | function |
//! |---|---|
//! | `P(f_n)`, `P(f̃_t)` (linear/log bins, multinomial σ) | [`histogram()`](histogram::histogram) |
//! | `P(α)`, `P(f_n, α)`, `P(f_n|α)` | [`angle_histogram`](histogram::angle_histogram), [`joint_histogram`](histogram::joint_histogram) |
//! | `a, a_n, a_t` with free phases | [`fourier_anisotropies`](anisotropy::fourier_anisotropies) |
//! | signed `a, a_n, a_t` in the stress frame, `τ/p` check | [`tensor_anisotropies`](anisotropy::tensor_anisotropies), [`stress_ratio_check`](anisotropy::stress_ratio_check) |
//! | per-bin MLE of `f^ν exp(−|(f−b)/2w|^δ)/N` | [`fit_stretched_exp`](fit_bin::fit_stretched_exp), [`fit_angular_bins`](fit_bin::fit_angular_bins) |
//! | Fourier fit `b(α)` (or `ν, w, δ`) | [`fit_bin_parameter`](fourier_fit::fit_bin_parameter) |
//! | joint fit, `P(f_n)` by α-integration, implied `a`, `a_n` | [`fit_joint()`](fit_joint::fit_joint), [`JointParams`](joint::JointParams) |
//! | joint fit by another estimator (fixed δ, binned least squares), with cluster-robust errors | [`fit_joint_sample`](fit_joint::fit_joint_sample), [`JointEstimator`](fit_joint::JointEstimator) |
//! | joint fits of a series (ν, δ shared), the step scatter ratio of a_b(γ) | [`fit_joint_series`](fit_joint::fit_joint_series), [`StepScatter`](fit_joint::StepScatter) |
//! | profile likelihood of `a_b` | [`profile_a_b`](fit_joint::profile_a_b) |
//! | Bessel form and exact series (`δ = 2`) | [`BesselForm`](bessel::BesselForm) |
//! | `y = m tanh(γ/γ₀)` across states | [`fit_tanh`](tanh_fit::fit_tanh) |
//! | goodness of fit (KS, χ²/dof) | [`GoodnessOfFit`](goodness::GoodnessOfFit), in every fit result |
//!
//! ```
//! use forcestat::fit_bin::{fit_angular_bins, AngularFitOptions};
//! use forcestat::fit_joint::{fit_joint, JointFitOptions};
//! use forcestat::fourier_fit::{fit_bin_parameter, BinParameter};
//! use forcestat::joint::JointParams;
//! use forcestat::sample::ContactSet;
//! use forcestat::synthetic;
//! use rand::SeedableRng;
//! // A synthetic state from the joint model, analysed end to end.
//! let truth = JointParams { nu: 0.3, b: 0.8, w: 0.35, delta: 1.8, a_b: 0.4, theta_b: 1.5 };
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
//! let (f, alpha) = synthetic::sample_joint(&truth, 20_000, &mut rng).unwrap();
//! let set = ContactSet::from_slices(&f, &vec![0.0; f.len()], &alpha).unwrap();
//! let bins = fit_angular_bins(&set, &AngularFitOptions::default()).unwrap();
//! assert_eq!(bins.len(), 12);
//! let b = fit_bin_parameter(&bins, BinParameter::B).unwrap();
//! assert!((b.harmonic.amplitude - 0.4).abs() < 5.0 * b.amplitude_err + 0.02);
//! let joint = fit_joint(&set, &JointFitOptions::default()).unwrap();
//! assert!((joint.params.a_b - 0.4).abs() < 5.0 * joint.errors.a_b);
//! assert!((joint.params.mean() - 1.0).abs() < 1e-8); // first-moment constraint
//! ```

/// The README's code blocks, compiled as doctests (`cargo test --doc`).
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;

pub mod anisotropy;
pub mod bessel;
pub mod csv;
#[cfg(feature = "dem-core")]
mod dem_bridge;
mod error;
pub mod fit_bin;
pub mod fit_joint;
pub mod fourier_fit;
pub mod goodness;
pub mod histogram;
pub mod joint;
mod linalg;
mod optimize;
pub mod quadrature;
pub mod sample;
pub mod stretched_exp;
pub mod synthetic;
pub mod tanh_fit;

pub use error::{ForcestatError, Result};
/// The `rand` (0.9) whose `Rng` the synthetic samplers take.
pub use rand;
