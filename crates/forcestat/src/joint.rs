//! The joint model of the paper (Eq. 6) with an angle-dependent shift,
//!
//! `P(f, α) = f^ν exp(−|(f − b(α))/(2w)|^δ)/N`, `b(α) = b[1 + a_b cos 2(α − θ_b)]`,
//!
//! `N = ∫_0^{2π} ∫_0^∞ f^ν exp(…) df dα`, and what it implies: the marginal
//! `P(f) = ∫_0^{2π} P(f, α) dα` (Eq. 7), the orientation distribution
//! `P(α) = ∫ P df` and the mean force `f̄_n(α)`, hence an implied fabric
//! anisotropy `a` and normal-force anisotropy `a_n`.
//!
//! **Sign convention.** The paper writes `b_n[1 − a_b cos 2α]`; forcestat
//! reports `(a_b ≥ 0, θ_b)` with `θ_b` the direction where `b(α)` is
//! largest (the compression axis), so the paper's form is recovered with
//! `α` measured from `θ_b + π/2`. No sign convention is assumed.
//!
//! **Numerics.** The α-integral of the normalisation is a trapezoid rule on
//! `[0, π)` (the integrand after the f-integral is smooth and periodic, so
//! convergence is spectral); each f-integral is Gauss–Legendre split at
//! `f = b(α)`. For the marginal `P(f)` at fixed `f` the α-integrand has a
//! kink where `b(α) = f` (non-integer `δ`), i.e. at
//! `cos 2(α − θ_b) = (f/b − 1)/a_b`; the Gauss–Legendre α-quadrature is split
//! there.

use crate::anisotropy::Harmonic;
use crate::error::{ForcestatError, Result};
use crate::linalg::weighted_lsq;
use crate::quadrature::gl32;
use crate::stretched_exp::{StretchedExp, ln_g, upper_limit};
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};

/// Parameters of the joint model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointParams {
    /// Power-law exponent `ν > −1`.
    pub nu: f64,
    /// Mean shift `b`.
    pub b: f64,
    /// Width `w > 0`.
    pub w: f64,
    /// Stretching exponent `δ > 0`.
    pub delta: f64,
    /// Relative amplitude `a_b` of `b(α)` (≥ 0 in fit output).
    pub a_b: f64,
    /// Direction of the maximum of `b(α)`, radians in `[0, π)`.
    pub theta_b: f64,
}

/// Fabric and normal-force anisotropies implied by a joint model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImpliedAnisotropies {
    /// Implied fabric `P(α) ∝ 1 + a cos 2(α − θ_c)` from `P(α) = ∫ P df`.
    pub fabric: Harmonic,
    /// Implied `f̄_n(α) = A₀[1 + a_n cos 2(α − θ_n)]`, by the same
    /// `P(α)`-weighted least squares that [`crate::anisotropy::fourier_anisotropies`] uses on data.
    pub normal: Harmonic,
    /// Signed tensor-method fabric anisotropy `2(F₁₁ − F₂₂)` in the frame of
    /// `θ_b` (docs/physics.md §5.2), comparable with [`crate::anisotropy::TensorAnisotropies::a`].
    pub tensor_a: f64,
    /// Signed tensor-method `a_n` in the frame of `θ_b`:
    /// `2(χⁿ₁₁ − χⁿ₂₂)/(χⁿ₁₁ + χⁿ₂₂) − a`, i.e. `(a + a_n)/(1 + a a_n/2) − a` in
    /// terms of the Fourier values.
    pub tensor_a_n: f64,
    /// Model mean `∬ f P`.
    pub mean_f: f64,
}

/// Trapezoid nodes on `[0, π)` for the α-integral of the normalisation.
pub(crate) const ALPHA_NODES: usize = 48;

impl JointParams {
    /// Checks the parameters (as for [`StretchedExp`], plus finite `a_b`, `θ_b`).
    pub fn validate(&self) -> Result<()> {
        StretchedExp {
            nu: self.nu,
            b: self.b,
            w: self.w,
            delta: self.delta,
        }
        .validate()?;
        for (name, v) in [("a_b", self.a_b), ("theta_b", self.theta_b)] {
            if !v.is_finite() {
                return Err(ForcestatError::InvalidParameter {
                    name,
                    value: v,
                    reason: "must be finite",
                });
            }
        }
        Ok(())
    }

    /// `b(α) = b[1 + a_b cos 2(α − θ_b)]`.
    pub fn b_at(&self, alpha: f64) -> f64 {
        self.b * (1.0 + self.a_b * (2.0 * (alpha - self.theta_b)).cos())
    }

    /// `ln[f^ν exp(−|(f − b(α))/(2w)|^δ)]`.
    pub fn ln_unnormalised(&self, f: f64, alpha: f64) -> f64 {
        ln_g(f, self.nu, self.b_at(alpha), self.w, self.delta)
    }

    /// The conditional `P(f|α)`, a stretched exponential with shift `b(α)`.
    pub fn conditional(&self, alpha: f64) -> StretchedExp {
        StretchedExp {
            nu: self.nu,
            b: self.b_at(alpha),
            w: self.w,
            delta: self.delta,
        }
    }

    /// `(α_j, Z(α_j), mean_j)` on the trapezoid nodes, with
    /// `Z(α) = ∫ f^ν e^{…} df` and `mean_j` the conditional mean.
    fn alpha_profile(&self, m: usize) -> Vec<(f64, f64, f64)> {
        (0..m)
            .map(|j| {
                let a = PI * j as f64 / m as f64;
                let c = self.conditional(a);
                (a, c.norm(), c.mean())
            })
            .collect()
    }

    /// Normalisation `N` over `[0, 2π) × [0, ∞)`.
    ///
    /// ```
    /// use forcestat::joint::JointParams;
    /// // docs/physics.md §6.5 reference value.
    /// let p = JointParams { nu: 0.3, b: 0.8, w: 0.35, delta: 2.0, a_b: 0.5, theta_b: 0.0 };
    /// assert!((p.norm() - 6.632604006).abs() < 1e-8);
    /// ```
    pub fn norm(&self) -> f64 {
        let prof = self.alpha_profile(ALPHA_NODES);
        2.0 * PI / ALPHA_NODES as f64 * prof.iter().map(|p| p.1).sum::<f64>()
    }

    /// Model mean `∬ f P(f, α)`.
    pub fn mean(&self) -> f64 {
        let prof = self.alpha_profile(ALPHA_NODES);
        let z: f64 = prof.iter().map(|p| p.1).sum();
        prof.iter().map(|p| p.1 * p.2).sum::<f64>() / z
    }

    /// `∫_0^{2π} f^ν exp(−|(f − b(α))/(2w)|^δ) dα` (not normalised), with the
    /// α-quadrature split where `b(α) = f`.
    pub fn alpha_integral_unnormalised(&self, f: f64) -> f64 {
        if f < 0.0 {
            return 0.0;
        }
        // Even and π-periodic in ψ = α − θ_b: 4 ∫_0^{π/2}.
        let g = |psi: f64| self.ln_unnormalised(f, psi + self.theta_b).exp();
        let r = if self.a_b != 0.0 && self.b != 0.0 {
            (f / self.b - 1.0) / self.a_b
        } else {
            f64::INFINITY
        };
        let gl = gl32();
        let s = if r.abs() < 1.0 {
            let root = 0.5 * r.acos();
            gl.integrate(0.0, root, g) + gl.integrate(root, FRAC_PI_2, g)
        } else {
            gl.integrate(0.0, FRAC_PI_2, g)
        };
        4.0 * s
    }

    /// The marginal `P(f) = ∫_0^{2π} P(f, α) dα` (Eq. 7 of the paper), by
    /// numerical α-integration; `norm` is [`JointParams::norm`] (pass it to
    /// avoid recomputing it for every `f`).
    ///
    /// ```
    /// use forcestat::joint::JointParams;
    /// let p = JointParams { nu: 0.3, b: 0.8, w: 0.35, delta: 1.8, a_b: 0.5, theta_b: 1.0 };
    /// let n = p.norm();
    /// assert!((p.marginal_f(1.0, n) - 0.7509769975).abs() < 1e-8); // docs/physics.md §6.5
    /// ```
    pub fn marginal_f(&self, f: f64, norm: f64) -> f64 {
        self.alpha_integral_unnormalised(f) / norm
    }

    /// The orientation marginal `P(α) = ∫ P(f, α) df`, normalised over `[0, 2π)`.
    pub fn marginal_alpha(&self, alpha: f64, norm: f64) -> f64 {
        self.conditional(alpha).norm() / norm
    }

    /// Fabric and mean-force anisotropies implied by the model.
    ///
    /// ```
    /// use forcestat::joint::JointParams;
    /// // docs/physics.md §6.4: implied a ≈ −0.23, a_n ≈ −0.30 about the axis of smallest b,
    /// // i.e. amplitudes 0.23 and 0.30 with phase θ_b.
    /// let p = JointParams { nu: 0.3, b: 0.8, w: 0.35, delta: 2.0, a_b: 0.5, theta_b: 0.0 };
    /// let imp = p.implied_anisotropies().unwrap();
    /// assert!((imp.fabric.amplitude - 0.23).abs() < 0.01);
    /// assert!((imp.tensor_a - 0.23).abs() < 0.01);
    /// assert!((imp.tensor_a_n - 0.30).abs() < 0.01);
    /// // The Fourier a_n (= A/A₀) is larger, mostly by the a·a_n/2 normalisation term.
    /// assert!(imp.normal.amplitude > imp.tensor_a_n + 0.01);
    /// // Both maxima lie along θ_b = 0 (phases are folded into [0, π)).
    /// assert!((2.0 * imp.fabric.phase).cos() > 1.0 - 1e-12);
    /// assert!((2.0 * imp.normal.phase).cos() > 1.0 - 1e-12);
    /// assert!((imp.mean_f - 0.989).abs() < 5e-4);
    /// ```
    pub fn implied_anisotropies(&self) -> Result<ImpliedAnisotropies> {
        self.validate()?;
        let prof = self.alpha_profile(64);
        let z: f64 = prof.iter().map(|p| p.1).sum();
        let c = prof.iter().map(|p| p.1 * (2.0 * p.0).cos()).sum::<f64>() / z;
        let s = prof.iter().map(|p| p.1 * (2.0 * p.0).sin()).sum::<f64>() / z;
        let x: Vec<Vec<f64>> = prof
            .iter()
            .map(|p| vec![1.0, (2.0 * p.0).cos(), (2.0 * p.0).sin()])
            .collect();
        let y: Vec<f64> = prof.iter().map(|p| p.2).collect();
        let w: Vec<f64> = prof.iter().map(|p| p.1).collect();
        let (beta, _) = weighted_lsq(&x, &y, &w).ok_or(ForcestatError::FitFailed {
            what: "implied anisotropies",
            message: "singular normal equations".into(),
        })?;
        let zm: f64 = prof.iter().map(|p| p.1 * p.2).sum();
        let psi2 = |a: f64| (2.0 * (a - self.theta_b)).cos();
        let tensor_a = 2.0 * prof.iter().map(|p| p.1 * psi2(p.0)).sum::<f64>() / z;
        let tensor_sum = 2.0 * prof.iter().map(|p| p.1 * p.2 * psi2(p.0)).sum::<f64>() / zm;
        Ok(ImpliedAnisotropies {
            fabric: Harmonic::from_cos_sin(2.0 * c, 2.0 * s),
            normal: Harmonic::from_cos_sin(beta[1] / beta[0], beta[2] / beta[0]),
            tensor_a,
            tensor_a_n: tensor_sum - tensor_a,
            mean_f: prof.iter().map(|p| p.1 * p.2).sum::<f64>() / z,
        })
    }

    /// Largest force worth tabulating: where `P(f|α)` is below `e^{−50}` for every α.
    pub fn f_max(&self) -> f64 {
        upper_limit(self.b.abs() * (1.0 + self.a_b.abs()), self.w, self.delta)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// docs/physics.md §6.5: the α-integrated unnormalised density at δ = 2 of
    /// ν = 0.3, b = 0.8, w = 0.35, a_b = 0.5, as (f, value); also the
    /// reference of the Bessel form's tests.
    pub(crate) const REFERENCE_UNNORMALISED: [(f64, f64); 7] = [
        (0.05, 0.9555258234),
        (0.5, 3.834517387),
        (0.8, 5.024477738),
        (1.2, 4.505089531),
        (2.0, 0.7386702146),
        (3.0, 2.794757539e-3),
        (4.0, 2.037401874e-7),
    ];

    fn reference(delta: f64) -> JointParams {
        JointParams {
            nu: 0.3,
            b: 0.8,
            w: 0.35,
            delta,
            a_b: 0.5,
            theta_b: 0.7,
        }
    }

    #[test]
    fn reference_values_of_physics_6_5() {
        let table = [
            (
                2.0,
                6.632604006,
                [0.5781315126, 0.7648936040, 0.1113695637, 4.213665608e-4],
            ),
            (
                1.8,
                6.619159398,
                [0.5701467673, 0.7509769975, 0.1271741039, 1.559446801e-3],
            ),
        ];
        for (delta, n_ref, p_ref) in table {
            let p = reference(delta);
            let n = p.norm();
            assert!((n / n_ref - 1.0).abs() < 2e-9, "N {n} vs {n_ref}");
            for (f, want) in [0.5, 1.0, 2.0, 3.0].iter().zip(p_ref) {
                let got = p.marginal_f(*f, n);
                assert!(
                    (got / want - 1.0).abs() < 2e-8,
                    "δ={delta} f={f}: {got} vs {want}"
                );
            }
        }
        let p = reference(2.0);
        for (f, want) in REFERENCE_UNNORMALISED {
            let got = p.alpha_integral_unnormalised(f);
            assert!((got / want - 1.0).abs() < 2e-9, "f={f}: {got} vs {want}");
        }
    }

    #[test]
    fn marginal_integrates_to_one_and_mean_matches() {
        // Independent check: ∫ P(f) df by graded Gauss–Legendre on the
        // marginal (a different route from N's α-trapezoid) equals 1.
        let p = reference(1.6);
        let n = p.norm();
        let edges = [
            0.0,
            1e-8,
            1e-5,
            1e-3,
            0.05,
            0.4,
            0.8,
            1.2,
            2.0,
            4.0,
            p.f_max(),
        ];
        let gl = crate::quadrature::GaussLegendre::new(48).unwrap();
        let (mut s0, mut s1) = (0.0, 0.0);
        for e in edges.windows(2) {
            s0 += gl.integrate(e[0], e[1], |f| p.marginal_f(f, n));
            s1 += gl.integrate(e[0], e[1], |f| f * p.marginal_f(f, n));
        }
        assert!((s0 - 1.0).abs() < 1e-7, "{s0}");
        assert!((s1 - p.mean()).abs() < 1e-7);
        // docs/physics.md §6.4: δ = 1.8 unconstrained mean 1.007.
        assert!((reference(1.8).mean() - 1.007).abs() < 5e-4);
    }
}
