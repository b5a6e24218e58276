//! Second-order Fourier fit of a per-bin parameter, e.g.
//! `b(α) = b[1 + a_b cos 2(α − θ_b)]` from the per-bin fits (the paper's
//! Eq. 5 up to the choice of phase: its `b[1 − a_b cos 2α]` has `α` measured
//! from `θ_b + π/2`). Weighted linear least squares on
//! `y_k = A₀ + A c̄_k + B s̄_k`, where `c̄_k, s̄_k` are `cos 2α`, `sin 2α`
//! averaged over bin `k` (`= sinc(Δα)·cos 2α_k`), so a finite bin width does
//! not shrink the amplitude. Errors by linear propagation.

use crate::anisotropy::Harmonic;
use crate::error::{ForcestatError, Result};
use crate::fit_bin::AngularBinFit;
use crate::linalg::weighted_lsq;
use serde::{Deserialize, Serialize};

/// Result of a harmonic fit `y(α) = y₀[1 + a cos 2(α − θ)]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HarmonicFit {
    /// Isotropic value `y₀`.
    pub mean: f64,
    /// Relative amplitude `a ≥ 0` and direction of the maximum `θ`.
    pub harmonic: Harmonic,
    /// σ(y₀).
    pub mean_err: f64,
    /// σ(a).
    pub amplitude_err: f64,
    /// σ(θ), radians.
    pub phase_err: f64,
    /// Weighted χ² of the fit.
    pub chi2: f64,
    /// Degrees of freedom (points − 3).
    pub dof: usize,
    /// χ²/dof.
    pub chi2_per_dof: f64,
}

/// Fits `y₀[1 + a cos 2(α − θ)]` to values at bin centres `alpha` of width
/// `bin_width` (0 for point values), with standard errors `sigma`.
///
/// ```
/// let c: Vec<f64> = (0..12).map(|k| (k as f64 + 0.5) * std::f64::consts::PI / 12.0).collect();
/// let w = std::f64::consts::PI / 12.0;
/// let sinc = w.sin() / w;
/// // Bin averages of 0.8 [1 + 0.4 cos 2(α − 1)].
/// let y: Vec<f64> = c.iter().map(|a| 0.8 * (1.0 + 0.4 * sinc * (2.0 * (a - 1.0)).cos())).collect();
/// let fit = forcestat::fourier_fit::fit_harmonic(&c, &y, &vec![0.01; 12], w).unwrap();
/// assert!((fit.harmonic.amplitude - 0.4).abs() < 1e-12);
/// assert!((fit.harmonic.phase - 1.0).abs() < 1e-12);
/// ```
pub fn fit_harmonic(
    alpha: &[f64],
    y: &[f64],
    sigma: &[f64],
    bin_width: f64,
) -> Result<HarmonicFit> {
    if alpha.len() != y.len() || alpha.len() != sigma.len() {
        return Err(ForcestatError::LengthMismatch {
            field: "y/sigma",
            expected: alpha.len(),
            got: y.len().min(sigma.len()),
        });
    }
    if alpha.len() < 3 {
        return Err(ForcestatError::TooFewSamples {
            what: "harmonic fit",
            needed: 3,
            got: alpha.len(),
        });
    }
    if let Some(i) = sigma.iter().position(|s| !(s.is_finite() && *s > 0.0)) {
        return Err(ForcestatError::InvalidPoint {
            fit: "harmonic fit",
            index: i,
            field: "sigma",
            value: sigma[i],
            reason: "standard errors must be finite and > 0",
        });
    }
    let sinc = if bin_width > 0.0 {
        bin_width.sin() / bin_width
    } else {
        1.0
    };
    let x: Vec<Vec<f64>> = alpha
        .iter()
        .map(|a| vec![1.0, sinc * (2.0 * a).cos(), sinc * (2.0 * a).sin()])
        .collect();
    let w: Vec<f64> = sigma.iter().map(|s| 1.0 / (s * s)).collect();
    let (beta, cov) = weighted_lsq(&x, y, &w).ok_or(ForcestatError::FitFailed {
        what: "harmonic fit",
        message: "bin centres do not determine cos 2α and sin 2α".into(),
    })?;
    let (a0, a, b) = (beta[0], beta[1], beta[2]);
    let r = a.hypot(b);
    let amp = r / a0;
    // Gradients of amplitude and phase with respect to (A₀, A, B).
    let ga = [
        -amp / a0,
        a / (a0 * r.max(1e-300)),
        b / (a0 * r.max(1e-300)),
    ];
    let gp = [
        0.0,
        -0.5 * b / (r * r).max(1e-300),
        0.5 * a / (r * r).max(1e-300),
    ];
    let var = |g: &[f64; 3]| -> f64 {
        let mut s = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                s += g[i] * cov[i][j] * g[j];
            }
        }
        s
    };
    let chi2: f64 = x
        .iter()
        .zip(y)
        .zip(&w)
        .map(|((row, yi), wi)| wi * (yi - row[0] * a0 - row[1] * a - row[2] * b).powi(2))
        .sum();
    let dof = alpha.len() - 3;
    Ok(HarmonicFit {
        mean: a0,
        harmonic: Harmonic::from_cos_sin(amp * a / r.max(1e-300), amp * b / r.max(1e-300)),
        mean_err: cov[0][0].sqrt(),
        amplitude_err: var(&ga).sqrt(),
        phase_err: var(&gp).sqrt(),
        chi2,
        dof,
        chi2_per_dof: if dof > 0 { chi2 / dof as f64 } else { f64::NAN },
    })
}

/// Which parameter of the per-bin fits to expand.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum BinParameter {
    /// `ν(α)`.
    Nu,
    /// `b(α)` (the paper's Eq. 5).
    B,
    /// `w(α)`.
    W,
    /// `δ(α)`.
    Delta,
}

/// Fourier fit of one parameter across the successful per-bin fits, e.g.
/// `fit_bin_parameter(&bins, BinParameter::B)` for `b(α)`, `a_b`, `θ_b`.
pub fn fit_bin_parameter(bins: &[AngularBinFit], which: BinParameter) -> Result<HarmonicFit> {
    let mut a = vec![];
    let mut y = vec![];
    let mut s = vec![];
    let mut width: f64 = 0.0;
    for bin in bins {
        if let Some(f) = &bin.fit {
            let (v, e) = match which {
                BinParameter::Nu => (f.params.nu, f.errors.nu),
                BinParameter::B => (f.params.b, f.errors.b),
                BinParameter::W => (f.params.w, f.errors.w),
                BinParameter::Delta => (f.params.delta, f.errors.delta),
            };
            if v.is_finite() && e.is_finite() && e > 0.0 {
                a.push(bin.alpha_center);
                y.push(v);
                s.push(e);
                width = width.max(bin.alpha_hi - bin.alpha_lo);
            }
        }
    }
    fit_harmonic(&a, &y, &s, width)
}
