//! The paper's Bessel-I₀ form of `P(f_n)` for `δ = 2` (Eq. 7) and the exact
//! series it approximates (docs/physics.md §6.5).
//!
//! With `δ = 2`, `b(α) = b[1 − a_b cos 2α]` and `u = f − b + a_b b cos 2α`:
//! `u²/(4w²) = (f − b)²/(4w²) − z cos 2α + C cos² 2α`,
//! `z = a_b b (b − f)/(2w²)`, `C = a_b² b²/(4w²)`. Dropping `C cos² 2α` gives
//!
//! `P(f) ≈ (2π/N) f^ν e^{−(f−b)²/(4w²)} I₀(z)` (paper, Eq. 7).
//!
//! Keeping it (`cos² 2α = (1 + cos 4α)/2`, Jacobi–Anger):
//!
//! `P(f) = (2π/N) f^ν e^{−(f−b)²/(4w²) − C/2} [I₀(C/2) I₀(z) + 2 Σ_{k≥1} (−1)^k I_k(C/2) I_{2k}(z)]`.
//!
//! Because `e^{−C cos² 2α} ∈ [e^{−C}, 1]`, the paper's form overestimates
//! the exact integrand pointwise: `1 ≤ paper/exact ≤ e^C`, with the ratio
//! tending to `e^C` in the tail. For `ν = 0.3, b = 0.8, w = 0.35, a_b = 0.5`
//! (`C = 0.327`) the ratio is 1.17 at the peak and 1.31 at `f = 4`. Bessel
//! functions are evaluated exponentially scaled (`e^{−|x|} I_n(x)`) so large
//! arguments do not overflow.

use crate::error::Result;
use crate::joint::JointParams;
use crate::quadrature::GaussLegendre;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// `e^{−|x|} I₀(x)`: power series for `|x| ≤ 30`, asymptotic series above.
///
/// ```
/// use forcestat::bessel::bessel_i0_scaled;
/// assert!((bessel_i0_scaled(1.0) - 1.2660658777520082 * (-1.0f64).exp()).abs() < 1e-15);
/// // Large argument: I₀(x) e^{−x} ≈ 1/√(2πx) (1 + 1/(8x)).
/// let x = 1e6;
/// let approx = (1.0 + 0.125 / x) / (2.0 * std::f64::consts::PI * x).sqrt();
/// assert!((bessel_i0_scaled(x) / approx - 1.0).abs() < 1e-12);
/// ```
pub fn bessel_i0_scaled(x: f64) -> f64 {
    let ax = x.abs();
    if ax <= 30.0 {
        let q = 0.25 * ax * ax;
        let (mut term, mut sum) = (1.0, 1.0);
        for k in 1..200 {
            term *= q / (k as f64 * k as f64);
            sum += term;
            if term < 1e-17 * sum {
                break;
            }
        }
        sum * (-ax).exp()
    } else {
        let (mut term, mut sum) = (1.0, 1.0);
        for k in 1..60 {
            let next = term * ((2 * k - 1) as f64).powi(2) / (8.0 * k as f64 * ax);
            if next > term {
                break;
            }
            term = next;
            sum += term;
            if term < 1e-17 * sum {
                break;
            }
        }
        sum / (2.0 * PI * ax).sqrt()
    }
}

/// `ln I₀(x)`, finite for any finite `x`.
pub fn ln_bessel_i0(x: f64) -> f64 {
    x.abs() + bessel_i0_scaled(x).ln()
}

/// `e^{−|x|} I_n(x)` for `n = 0..=n_max` (Miller's backward recurrence,
/// normalised by [`bessel_i0_scaled`]).
///
/// ```
/// let v = forcestat::bessel::bessel_i_scaled(2, 1.0);
/// let e = (-1.0f64).exp();
/// assert!((v[1] - 0.5651591039924851 * e).abs() < 1e-15);
/// assert!((v[2] - 0.1357476697670383 * e).abs() < 1e-15);
/// ```
pub fn bessel_i_scaled(n_max: usize, x: f64) -> Vec<f64> {
    let mut out = vec![0.0; n_max + 1];
    if x == 0.0 {
        out[0] = 1.0;
        return out;
    }
    let ax = x.abs();
    let start = n_max + 40 + (2.0 * ax).ceil() as usize;
    let (mut ip1, mut i) = (0.0f64, 1e-280f64);
    let mut vals = vec![0.0; n_max + 1];
    for k in (1..=start).rev() {
        let im1 = 2.0 * k as f64 / ax * i + ip1;
        ip1 = i;
        i = im1;
        if k - 1 <= n_max {
            vals[k - 1] = i;
        }
        if i.abs() > 1e250 {
            ip1 *= 1e-250;
            i *= 1e-250;
            for v in &mut vals {
                *v *= 1e-250;
            }
        }
    }
    let scale = bessel_i0_scaled(ax) / vals[0];
    for n in 0..=n_max {
        let sign = if x < 0.0 && n % 2 == 1 { -1.0 } else { 1.0 };
        out[n] = sign * vals[n] * scale;
    }
    out
}

/// The `δ = 2` joint form and its α-integral three ways.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BesselForm {
    /// `ν`.
    pub nu: f64,
    /// `b`.
    pub b: f64,
    /// `w`.
    pub w: f64,
    /// `a_b` (sign irrelevant).
    pub a_b: f64,
}

impl BesselForm {
    /// From a joint fit's parameters (δ is set to 2, the phase dropped).
    pub fn from_joint(p: &JointParams) -> Self {
        Self {
            nu: p.nu,
            b: p.b,
            w: p.w,
            a_b: p.a_b,
        }
    }

    /// `C = a_b² b²/(4w²)`, the coefficient of the dropped term.
    pub fn dropped_coefficient(&self) -> f64 {
        (self.a_b * self.b / (2.0 * self.w)).powi(2)
    }

    fn z(&self, f: f64) -> f64 {
        self.a_b * self.b * (self.b - f) / (2.0 * self.w * self.w)
    }

    fn ln_base(&self, f: f64) -> f64 {
        let lf = if self.nu == 0.0 {
            0.0
        } else {
            self.nu * f.ln()
        };
        (2.0 * PI).ln() + lf - (f - self.b).powi(2) / (4.0 * self.w * self.w)
    }

    /// Paper's Eq. 7 without `1/N`: `2π f^ν e^{−(f−b)²/(4w²)} I₀(z)`.
    pub fn paper_unnormalised(&self, f: f64) -> f64 {
        if f <= 0.0 {
            return 0.0;
        }
        (self.ln_base(f) + ln_bessel_i0(self.z(f))).exp()
    }

    /// Exact α-integral by the Bessel series (40 terms).
    pub fn series_unnormalised(&self, f: f64) -> f64 {
        if f <= 0.0 {
            return 0.0;
        }
        let half_c = 0.5 * self.dropped_coefficient();
        let z = self.z(f);
        const K: usize = 40;
        let ic = bessel_i_scaled(K, half_c);
        let iz = bessel_i_scaled(2 * K, z);
        let mut s = ic[0] * iz[0];
        for k in 1..=K {
            let t = 2.0 * ic[k] * iz[2 * k];
            s += if k % 2 == 1 { -t } else { t };
        }
        // e^{−C/2} from the expansion cancels the e^{+C/2} of the scaled I_k(C/2).
        (self.ln_base(f) + z.abs()).exp() * s
    }

    /// Exact α-integral by numerical quadrature of the joint form.
    pub fn numerical_unnormalised(&self, f: f64) -> f64 {
        self.joint().alpha_integral_unnormalised(f)
    }

    /// The `δ = 2` joint parameters.
    pub fn joint(&self) -> JointParams {
        JointParams {
            nu: self.nu,
            b: self.b,
            w: self.w,
            delta: 2.0,
            a_b: self.a_b,
            theta_b: 0.0,
        }
    }

    /// Joint normalisation `N` (δ = 2); the paper divides Eq. 7 by it.
    pub fn joint_norm(&self) -> f64 {
        self.joint().norm()
    }

    /// `∫ paper_unnormalised df` (> `N`: the paper's form is not normalised).
    pub fn paper_integral(&self) -> Result<f64> {
        let gl = GaussLegendre::new(48)?;
        let hi = self.joint().f_max();
        let edges = [0.0, 1e-8, 1e-5, 1e-3, 0.05, 0.25 * hi, 0.5 * hi, hi];
        Ok(edges
            .windows(2)
            .map(|e| gl.integrate(e[0], e[1], |f| self.paper_unnormalised(f)))
            .sum())
    }

    /// The curves a report needs at forces `f`: paper form over `N` (as the
    /// paper plots it), paper form renormalised to 1, and the exact marginal.
    pub fn curves(&self, f: &[f64]) -> Result<BesselCurves> {
        let n = self.joint_norm();
        let pi = self.paper_integral()?;
        Ok(BesselCurves {
            f: f.to_vec(),
            paper: f.iter().map(|&x| self.paper_unnormalised(x) / n).collect(),
            paper_renormalised: f.iter().map(|&x| self.paper_unnormalised(x) / pi).collect(),
            exact: f.iter().map(|&x| self.series_unnormalised(x) / n).collect(),
            paper_integral_over_norm: pi / n,
            dropped_coefficient: self.dropped_coefficient(),
        })
    }
}

/// Tabulated Bessel-form curves.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BesselCurves {
    /// Forces.
    pub f: Vec<f64>,
    /// Paper's Eq. 7 with its `2π/N`.
    pub paper: Vec<f64>,
    /// Paper's form renormalised to integrate to 1.
    pub paper_renormalised: Vec<f64>,
    /// Exact `δ = 2` marginal (series).
    pub exact: Vec<f64>,
    /// `∫ paper / N` (1.18 for the docs/physics.md example).
    pub paper_integral_over_norm: f64,
    /// `C = a_b² b²/(4w²)`.
    pub dropped_coefficient: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example() -> BesselForm {
        BesselForm {
            nu: 0.3,
            b: 0.8,
            w: 0.35,
            a_b: 0.5,
        }
    }

    #[test]
    fn series_and_quadrature_match_reference_values() {
        let p = example();
        for (f, want) in crate::joint::tests::REFERENCE_UNNORMALISED {
            let s = p.series_unnormalised(f);
            let q = p.numerical_unnormalised(f);
            assert!((s / want - 1.0).abs() < 2e-9, "series f={f}: {s}");
            assert!((s / q - 1.0).abs() < 1e-12, "series vs quadrature f={f}");
        }
    }

    #[test]
    fn paper_form_differs_by_the_documented_amount() {
        let p = example();
        let c = p.dropped_coefficient();
        assert!((c - 0.32653).abs() < 1e-4);
        let mut prev = 0.0;
        for i in 1..=80 {
            let f = 0.05 * i as f64;
            let r = p.paper_unnormalised(f) / p.series_unnormalised(f);
            assert!(r >= 1.0 - 1e-12 && r <= c.exp() + 1e-12, "f={f}: {r}");
            if f > p.b {
                assert!(r >= prev - 1e-12, "ratio grows in the tail");
                prev = r;
            }
        }
        // docs/physics.md §6.5: 1.23 at f = 2, 1.28 at f = 3, 1.31 at f = 4; integral 1.18 N.
        for (f, want) in [(2.0, 1.23), (3.0, 1.28), (4.0, 1.31)] {
            let r = p.paper_unnormalised(f) / p.series_unnormalised(f);
            assert!((r - want).abs() < 0.005, "f={f}: {r}");
        }
        let curves = p.curves(&[1.0]).unwrap();
        assert!((curves.paper_integral_over_norm - 1.18).abs() < 0.005);
    }

    #[test]
    fn paper_form_is_exact_when_the_dropped_term_vanishes() {
        // C → 0 with z finite: a_b → 0 at fixed w keeps z ∝ a_b; use a_b small
        // and a large b/w so z stays O(1) while C = O(a_b²).
        for a_b in [1e-3, 1e-4, 1e-5] {
            let p = BesselForm {
                nu: 0.3,
                b: 0.8,
                w: 0.35,
                a_b,
            };
            let c = p.dropped_coefficient();
            for f in [0.2, 0.8, 1.5, 2.5] {
                let r = p.paper_unnormalised(f) / p.numerical_unnormalised(f);
                assert!(
                    (r - 1.0).abs() <= c * 1.0001 + 1e-13,
                    "a_b={a_b} f={f}: {r}"
                );
            }
        }
    }

    #[test]
    fn scaled_bessel_is_stable_for_large_arguments() {
        // Consistency of the two branches at the switch and the recurrence I_{n−1} − I_{n+1} = (2n/x) I_n.
        let a = bessel_i0_scaled(30.0);
        let b = bessel_i0_scaled(30.000001);
        assert!((a / b - 1.0).abs() < 1e-7);
        for x in [0.3, 5.0, 40.0, 700.0, 1e4] {
            let v = bessel_i_scaled(10, x);
            for n in 1..10 {
                let lhs = v[n - 1] - v[n + 1];
                let rhs = 2.0 * n as f64 / x * v[n];
                assert!((lhs - rhs).abs() < 1e-13 * v[0], "x={x} n={n}");
            }
            assert!(ln_bessel_i0(x).is_finite());
        }
    }
}
