//! Second-order anisotropies of fabric and forces, by two routes.
//!
//! **Fourier route (free phases).** With `⟨·⟩` the mean over contacts and
//! `α ∈ [0, π)`:
//!
//! * fabric: `P(α) = (1/2π)[1 + a cos 2(α − θ_c)]`, estimated from
//!   `⟨cos 2α⟩ = (a/2) cos 2θ_c`, `⟨sin 2α⟩ = (a/2) sin 2θ_c`;
//! * normal force: `f̄_n(α) = A₀ + A cos 2α + B sin 2α` by linear least
//!   squares over all contacts, so `a_n = √(A² + B²)/A₀`, `θ_n = ½ atan2(B, A)`
//!   (with `⟨f_n⟩ = 1`, `A₀ = 1/(1 + a a_n/2)`, not exactly 1);
//! * tangential force: `f̄_t(α) = C₀ − ⟨F_n⟩ a_t sin 2(α − θ_t)` (Radjai's minus
//!   sign, `t = ẑ × n`), `a_t ≥ 0`.
//!
//! Every phase is the direction of the maximum of the harmonic (for
//! `f̄_t`, of `−f̄_t`), in `[0, π)`. Amplitudes are `≥ 0`. Use
//! [`Harmonic::signed_along`] to get the signed value about an axis.
//!
//! **Tensor route (signed, in the principal frame of a given stress).**
//! `F_ab = ⟨n_a n_b⟩`, `χⁿ_ab = ⟨F_n n_a n_b⟩/⟨F_n⟩`,
//! `χᵗ_ab = sym⟨f_t t_a n_b⟩/⟨F_n⟩`, `ξ = χⁿ + χᵗ`, rotated so that axis 1 is
//! the major principal stress (compression positive):
//! `a = 2(F₁₁ − F₂₂)`, `a + a_n = 2(χⁿ₁₁ − χⁿ₂₂)/(χⁿ₁₁ + χⁿ₂₂)`,
//! `a + a_n + a_t = 2(ξ₁₁ − ξ₂₂)/(ξ₁₁ + ξ₂₂)`.
//! Then `τ/p ≈ (a + a_n + a_t)/2` (docs/physics.md §5.2).

use crate::error::{ForcestatError, Result};
use crate::linalg::weighted_lsq;
use crate::sample::{ContactSet, fold_angle};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A second-order harmonic `amplitude · cos 2(α − phase)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Harmonic {
    /// Amplitude `≥ 0` (relative to the isotropic part).
    pub amplitude: f64,
    /// Direction of the maximum, radians in `[0, π)`.
    pub phase: f64,
}

impl Harmonic {
    /// Harmonic from Cartesian coefficients `c cos 2α + s sin 2α`.
    pub fn from_cos_sin(c: f64, s: f64) -> Self {
        Self {
            amplitude: c.hypot(s),
            phase: fold_angle(0.5 * s.atan2(c)),
        }
    }

    /// Signed amplitude about the axis `theta`: `amplitude · cos 2(phase − theta)`.
    ///
    /// ```
    /// use forcestat::anisotropy::Harmonic;
    /// let h = Harmonic { amplitude: 0.3, phase: std::f64::consts::FRAC_PI_2 };
    /// assert!((h.signed_along(0.0) + 0.3).abs() < 1e-15);
    /// ```
    pub fn signed_along(&self, theta: f64) -> f64 {
        self.amplitude * (2.0 * (self.phase - theta)).cos()
    }
}

/// Fourier anisotropies with free phases.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FourierAnisotropies {
    /// Fabric `a`, `θ_c`.
    pub fabric: Harmonic,
    /// Normal force `a_n`, `θ_n`.
    pub normal: Harmonic,
    /// Tangential force `a_t`, `θ_t`.
    pub tangential: Harmonic,
    /// Isotropic part `A₀` of `f̄_n(α)`, in units of `⟨F_n⟩`.
    pub normal_constant: f64,
    /// Constant part `C₀` of `f̄_t(α)`, in units of `⟨F_n⟩` (≈ 0 for balanced data).
    pub tangential_constant: f64,
    /// Number of contacts.
    pub n: usize,
}

fn need(what: &'static str, needed: usize, got: usize) -> Result<()> {
    if got < needed {
        Err(ForcestatError::TooFewSamples { what, needed, got })
    } else {
        Ok(())
    }
}

/// The mean normal force, which every normalised estimator divides by.
fn positive_mean_f_n(set: &ContactSet) -> Result<f64> {
    let mean_fn = set.mean_f_n();
    if mean_fn > 0.0 {
        Ok(mean_fn)
    } else {
        Err(ForcestatError::InvalidParameter {
            name: "mean f_n",
            value: mean_fn,
            reason: "need a positive mean normal force",
        })
    }
}

/// Fourier anisotropies of a contact set (see the module docs).
///
/// ```
/// use forcestat::anisotropy::fourier_anisotropies;
/// use forcestat::sample::ContactSet;
/// // Forces 1 + 0.4 cos 2α on 8 evenly spaced angles, no friction.
/// let a: Vec<f64> = (0..8).map(|i| i as f64 * std::f64::consts::PI / 8.0).collect();
/// let f: Vec<f64> = a.iter().map(|x| 1.0 + 0.4 * (2.0 * x).cos()).collect();
/// let s = ContactSet::from_slices(&f, &vec![0.0; 8], &a).unwrap();
/// let r = fourier_anisotropies(&s).unwrap();
/// assert!(r.fabric.amplitude < 1e-15);
/// assert!((r.normal.amplitude - 0.4).abs() < 1e-14);
/// assert!(r.normal.phase.abs() < 1e-14);
/// ```
pub fn fourier_anisotropies(set: &ContactSet) -> Result<FourierAnisotropies> {
    need("Fourier anisotropies", 3, set.len())?;
    let mean_fn = positive_mean_f_n(set)?;
    let n = set.len() as f64;
    let (mut c, mut s) = (0.0, 0.0);
    let mut x = Vec::with_capacity(set.len());
    for &a in set.alpha() {
        let (s2, c2) = (2.0 * a).sin_cos();
        c += c2;
        s += s2;
        x.push(vec![1.0, c2, s2]);
    }
    let fabric = Harmonic::from_cos_sin(2.0 * c / n, 2.0 * s / n);
    let w = vec![1.0; set.len()];
    let yn: Vec<f64> = set.f_n().iter().map(|f| f / mean_fn).collect();
    let fail = || ForcestatError::FitFailed {
        what: "Fourier anisotropies",
        message: "orientations do not determine the cos 2α, sin 2α terms (all contacts parallel?)"
            .into(),
    };
    let (bn, _) = weighted_lsq(&x, &yn, &w).ok_or_else(fail)?;
    let yt: Vec<f64> = set.f_t().iter().map(|f| f / mean_fn).collect();
    let (bt, _) = weighted_lsq(&x, &yt, &w).ok_or_else(fail)?;
    let normal = Harmonic::from_cos_sin(bn[1] / bn[0], bn[2] / bn[0]);
    // −a_t sin 2(α − θ_t) = a_t sin 2θ_t cos 2α − a_t cos 2θ_t sin 2α.
    let a_t = bt[1].hypot(bt[2]);
    let theta_t = fold_angle(0.5 * bt[1].atan2(-bt[2]));
    Ok(FourierAnisotropies {
        fabric,
        normal,
        tangential: Harmonic {
            amplitude: a_t,
            phase: theta_t,
        },
        normal_constant: bn[0],
        tangential_constant: bt[0],
        n: set.len(),
    })
}

/// Pressure, shear stress and principal direction of a 2D stress tensor
/// (compression positive), of its symmetric part:
///
/// `p = (σ_xx + σ_yy)/2`, `τ = √((σ_xx − σ_yy)²/4 + σ_xy²)`,
/// `σ₁,₂ = p ∓ τ`, `θ_σ = ½ atan2(2σ_xy, σ_xx − σ_yy)` folded into `[0, π)`.
///
/// Built from a tensor by [`stress_invariants`] (layout
/// `sigma[a][b] = σ_ab`, a, b ∈ {x = 0, y = 1}, row by row; σ_xy taken as
/// `(σ_xy + σ_yx)/2`). With the feature `dem-core`, also from dem-core's
/// `observables::Stress` by `StressInvariants::try_from(&stress)`: the same
/// p, τ, σ₁, σ₂, and its `major_axis`, which lies in `(−π/2, π/2]`, folded
/// into `[0, π)` (`θ_σ = major_axis mod π`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StressInvariants {
    /// Smaller eigenvalue `σ₁` (of the symmetrised tensor).
    pub sigma_1: f64,
    /// Larger eigenvalue `σ₂`.
    pub sigma_2: f64,
    /// `p = (σ₁ + σ₂)/2`.
    pub p: f64,
    /// `τ = (σ₂ − σ₁)/2`.
    pub tau: f64,
    /// `τ/p`.
    pub tau_over_p: f64,
    /// Direction of the major principal stress `σ₂`, `½ atan2(2σ_xy, σ_xx − σ_yy)`
    /// in radians, folded into `[0, π)`.
    pub theta_sigma: f64,
}

/// Invariants of a stress tensor (compression positive), symmetrised first.
///
/// ```
/// let s = forcestat::anisotropy::stress_invariants([[1.0, 0.0], [0.0, 3.0]]).unwrap();
/// assert_eq!((s.p, s.tau), (2.0, 1.0));
/// assert!((s.theta_sigma - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
/// ```
pub fn stress_invariants(sigma: [[f64; 2]; 2]) -> Result<StressInvariants> {
    check_finite(&sigma)?;
    let sxy = 0.5 * (sigma[0][1] + sigma[1][0]);
    let p = 0.5 * (sigma[0][0] + sigma[1][1]);
    let tau = (0.25 * (sigma[0][0] - sigma[1][1]).powi(2) + sxy * sxy).sqrt();
    StressInvariants::from_invariants(p, tau, 0.5 * (2.0 * sxy).atan2(sigma[0][0] - sigma[1][1]))
}

/// [`crate::ForcestatError::InvalidParameter`] unless every component of
/// the tensor is finite.
pub(crate) fn check_finite(sigma: &[[f64; 2]; 2]) -> Result<()> {
    if sigma.iter().flatten().any(|v| !v.is_finite()) {
        return Err(ForcestatError::InvalidParameter {
            name: "stress",
            value: f64::NAN,
            reason: "stress tensor components must be finite",
        });
    }
    Ok(())
}

impl StressInvariants {
    /// The invariants of p, τ and the major axis `axis` (any angle: it is
    /// folded into `[0, π)`); p ≤ 0 is an error.
    pub(crate) fn from_invariants(p: f64, tau: f64, axis: f64) -> Result<StressInvariants> {
        if p <= 0.0 {
            return Err(ForcestatError::InvalidParameter {
                name: "pressure",
                value: p,
                reason: "need p > 0 (compression positive)",
            });
        }
        Ok(StressInvariants {
            sigma_1: p - tau,
            sigma_2: p + tau,
            p,
            tau,
            tau_over_p: tau / p,
            theta_sigma: fold_angle(axis),
        })
    }
}

/// Signed anisotropies in the principal frame of a stress tensor.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TensorAnisotropies {
    /// Fabric anisotropy `a = 2(F₁₁ − F₂₂)`.
    pub a: f64,
    /// Normal-force anisotropy `a_n`.
    pub a_n: f64,
    /// Tangential-force anisotropy `a_t`.
    pub a_t: f64,
    /// Axis 1 of the frame (major principal stress), radians.
    pub theta_sigma: f64,
}

/// Tensor (signed) anisotropies in the principal frame of `stress`; see the
/// module docs for the equations.
pub fn tensor_anisotropies(set: &ContactSet, stress: [[f64; 2]; 2]) -> Result<TensorAnisotropies> {
    let inv = stress_invariants(stress)?;
    tensor_anisotropies_along(set, inv.theta_sigma)
}

/// Tensor anisotropies in the frame whose axis 1 points along `theta`.
pub fn tensor_anisotropies_along(set: &ContactSet, theta: f64) -> Result<TensorAnisotropies> {
    need("tensor anisotropies", 1, set.len())?;
    positive_mean_f_n(set)?;
    // Work with α' = α − θ directly: the 11 and 22 components in the rotated
    // frame are averages of cos² and sin² of α'.
    let n = set.len() as f64;
    let (mut f11, mut f22) = (0.0, 0.0);
    let (mut x11, mut x22) = (0.0, 0.0);
    let (mut t11, mut t22) = (0.0, 0.0);
    for i in 0..set.len() {
        let (s, c) = (set.alpha()[i] - theta).sin_cos();
        let fnv = set.f_n()[i];
        let ft = set.f_t()[i];
        f11 += c * c;
        f22 += s * s;
        x11 += fnv * c * c;
        x22 += fnv * s * s;
        // t = (−s, c); (t ⊗ n)_11 = −s c, (t ⊗ n)_22 = c s (diagonal needs no symmetrising).
        t11 += -ft * s * c;
        t22 += ft * c * s;
    }
    let a = 2.0 * (f11 - f22) / n;
    let an_plus = 2.0 * (x11 - x22) / (x11 + x22);
    let (xi11, xi22) = (x11 + t11, x22 + t22);
    let all = 2.0 * (xi11 - xi22) / (xi11 + xi22);
    Ok(TensorAnisotropies {
        a,
        a_n: an_plus - a,
        a_t: all - an_plus,
        theta_sigma: fold_angle(theta),
    })
}

/// Check of `τ/p ≈ (a + a_n + a_t)/2` against a given stress tensor.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StressRatioCheck {
    /// Measured `τ/p` of the stress tensor.
    pub tau_over_p: f64,
    /// `(a + a_n + a_t)/2`.
    pub first_order: f64,
    /// `½(a + a_n + a_t)/(1 + ½ a a_n)`, the same relation with the `a a_n` term kept.
    pub second_order: f64,
    /// `first_order − tau_over_p`.
    pub deviation: f64,
}

/// Compares `τ/p` of `stress` with the anisotropy sum.
///
/// ```
/// use forcestat::anisotropy::{stress_ratio_check, TensorAnisotropies};
/// let an = TensorAnisotropies { a: 0.1, a_n: 0.2, a_t: 0.04, theta_sigma: 0.0 };
/// let c = stress_ratio_check(&an, [[1.17, 0.0], [0.0, 0.83]]).unwrap();
/// assert!((c.tau_over_p - 0.17).abs() < 1e-12);
/// assert!((c.first_order - 0.17).abs() < 1e-12);
/// ```
pub fn stress_ratio_check(
    aniso: &TensorAnisotropies,
    stress: [[f64; 2]; 2],
) -> Result<StressRatioCheck> {
    let inv = stress_invariants(stress)?;
    let sum = aniso.a + aniso.a_n + aniso.a_t;
    Ok(StressRatioCheck {
        tau_over_p: inv.tau_over_p,
        first_order: 0.5 * sum,
        second_order: 0.5 * sum / (1.0 + 0.5 * aniso.a * aniso.a_n),
        deviation: 0.5 * sum - inv.tau_over_p,
    })
}

/// Generates a deterministic ("noiseless") sample whose orientations follow
/// `P(α) ∝ 1 + a cos 2(α − θ_c)` exactly in the quantile sense: `α_j` solves
/// `F(α_j) = (j + ½)/m`. Because `F⁻¹(u) − πu` is smooth and periodic, every
/// contact average of a smooth π-periodic function is then exact to
/// round-off for moderate `m` (spectral accuracy of the midpoint rule).
pub fn quantile_orientations(m: usize, a: f64, theta_c: f64) -> Result<Vec<f64>> {
    if a.is_nan() || a.abs() >= 1.0 {
        return Err(ForcestatError::InvalidParameter {
            name: "a",
            value: a,
            reason: "need |a| < 1 for a positive density",
        });
    }
    // With ψ = α − θ_c: F(ψ) = [ψ + (a/2) sin 2ψ]/π on [0, π).
    let mut out = Vec::with_capacity(m);
    for j in 0..m {
        let u = (j as f64 + 0.5) / m as f64;
        let mut psi = PI * u;
        for _ in 0..60 {
            let g = psi + 0.5 * a * (2.0 * psi).sin() - PI * u;
            let dg = 1.0 + a * (2.0 * psi).cos();
            let step = g / dg;
            psi -= step;
            if step.abs() < 1e-16 {
                break;
            }
        }
        out.push(fold_angle(psi + theta_c));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};

    fn phase_gap(a: f64, b: f64) -> f64 {
        let d = fold_angle(a - b);
        d.min(PI - d)
    }

    /// Noiseless data with the exact second-order forms.
    fn noiseless(a: f64, tc: f64, an: f64, tn: f64, at: f64, tt: f64, scale: f64) -> ContactSet {
        let alpha = quantile_orientations(4000, a, tc).unwrap();
        let f_n: Vec<f64> = alpha
            .iter()
            .map(|x| scale * (1.0 + an * (2.0 * (x - tn)).cos()))
            .collect();
        let mean = f_n.iter().sum::<f64>() / f_n.len() as f64;
        let f_t: Vec<f64> = alpha
            .iter()
            .map(|x| -mean * at * (2.0 * (x - tt)).sin())
            .collect();
        ContactSet::from_slices(&f_n, &f_t, &alpha).unwrap()
    }

    #[test]
    fn noiseless_fourier_data_recover_amplitudes_and_phases() {
        for &(a, tc, an, tn, at, tt) in &[
            (0.08, 0.3, 0.30, 0.35, 0.04, 0.4),
            (0.2, 2.0, 0.5, 1.9, 0.1, 2.9),
            (0.01, 0.0, 0.05, 3.0, 0.2, 1.0),
        ] {
            let s = noiseless(a, tc, an, tn, at, tt, 3.7);
            let r = fourier_anisotropies(&s).unwrap();
            assert!((r.fabric.amplitude - a).abs() < 1e-12, "{r:?}");
            assert!(phase_gap(r.fabric.phase, tc) < 1e-12);
            assert!((r.normal.amplitude - an).abs() < 1e-12, "{r:?}");
            assert!(phase_gap(r.normal.phase, tn) < 1e-12);
            assert!((r.tangential.amplitude - at).abs() < 1e-12, "{r:?}");
            assert!(phase_gap(r.tangential.phase, tt) < 1e-12);
            assert!(r.tangential_constant.abs() < 1e-12);
        }
    }

    #[test]
    fn tensor_method_matches_fourier_when_phases_coincide() {
        // Aligned phases: signed tensor values and the τ/p relation of docs/physics.md §5.2.
        let (a, an, at, th) = (0.08, 0.30, 0.04, 0.2);
        let s = noiseless(a, th, an, th, at, th, 1.0);
        // Stress with branch length 1: σ ∝ Σ F ⊗ n.
        let mut sig = [[0.0; 2]; 2];
        for i in 0..s.len() {
            let (sn, c) = s.alpha()[i].sin_cos();
            let n = [c, sn];
            let t = [-sn, c];
            for p in 0..2 {
                for q in 0..2 {
                    sig[p][q] += (s.f_n()[i] * n[p] + s.f_t()[i] * t[p]) * n[q];
                }
            }
        }
        let ta = tensor_anisotropies(&s, sig).unwrap();
        assert!(phase_gap(ta.theta_sigma, th) < 1e-12);
        // Exact identities of the tensor method: a = 2(F11 − F22) = a for this fabric.
        assert!((ta.a - a).abs() < 1e-12);
        let check = stress_ratio_check(&ta, sig).unwrap();
        // ξ ∝ σ when l ∥ n, so the tensor sum is exactly 2τ/p.
        assert!(check.deviation.abs() < 1e-12, "{check:?}");
        // And the tensor a_n, a_t agree with the Fourier ones to O(a a_n).
        assert!((ta.a_n - an).abs() < 0.02, "{ta:?}");
        assert!((ta.a_t - at).abs() < 0.01, "{ta:?}");
    }

    #[test]
    fn rotating_every_alpha_by_pi_changes_nothing() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let n = 500;
        let f: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * 2.0).collect();
        let t: Vec<f64> = (0..n).map(|_| rng.random::<f64>() - 0.5).collect();
        let a: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * PI).collect();
        let ap: Vec<f64> = a.iter().map(|x| x + PI).collect();
        let s1 = ContactSet::from_slices(&f, &t, &a).unwrap();
        let s2 = ContactSet::from_slices(&f, &t, &ap).unwrap();
        let r1 = fourier_anisotropies(&s1).unwrap();
        let r2 = fourier_anisotropies(&s2).unwrap();
        for (x, y) in [
            (r1.fabric, r2.fabric),
            (r1.normal, r2.normal),
            (r1.tangential, r2.tangential),
        ] {
            assert!((x.amplitude - y.amplitude).abs() < 1e-12);
            assert!(phase_gap(x.phase, y.phase) < 1e-9);
        }
        let sig = [[1.2, 0.1], [0.1, 0.9]];
        let t1 = tensor_anisotropies(&s1, sig).unwrap();
        let t2 = tensor_anisotropies(&s2, sig).unwrap();
        assert!((t1.a - t2.a).abs() < 1e-12);
        assert!((t1.a_n - t2.a_n).abs() < 1e-12);
        assert!((t1.a_t - t2.a_t).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn scaling_forces_changes_no_normalised_quantity(scale in 1e-3f64..1e3, seed in 0u64..1000) {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let n = 200;
            let f: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * 2.0).collect();
            let t: Vec<f64> = (0..n).map(|_| rng.random::<f64>() - 0.5).collect();
            let a: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * PI).collect();
            let fs: Vec<f64> = f.iter().map(|x| x * scale).collect();
            let ts: Vec<f64> = t.iter().map(|x| x * scale).collect();
            let s1 = ContactSet::from_slices(&f, &t, &a).unwrap();
            let s2 = ContactSet::from_slices(&fs, &ts, &a).unwrap();
            let r1 = fourier_anisotropies(&s1).unwrap();
            let r2 = fourier_anisotropies(&s2).unwrap();
            prop_assert!((r1.normal.amplitude - r2.normal.amplitude).abs() < 1e-10);
            prop_assert!((r1.tangential.amplitude - r2.tangential.amplitude).abs() < 1e-10);
            prop_assert!(phase_gap(r1.normal.phase, r2.normal.phase) < 1e-8);
            let t1 = tensor_anisotropies_along(&s1, 0.3).unwrap();
            let t2 = tensor_anisotropies_along(&s2, 0.3).unwrap();
            prop_assert!((t1.a_n - t2.a_n).abs() < 1e-10 && (t1.a_t - t2.a_t).abs() < 1e-10);
            let n1 = s1.normalised_f_n().unwrap();
            let n2 = s2.normalised_f_n().unwrap();
            let m1 = s1.normalised_abs_f_t().unwrap();
            let m2 = s2.normalised_abs_f_t().unwrap();
            for i in 0..n {
                prop_assert!((n1[i] - n2[i]).abs() < 1e-12 * (1.0 + n1[i]));
                prop_assert!((m1[i] - m2[i]).abs() < 1e-12 * (1.0 + m1[i]));
            }
        }
    }
}
