//! The stretched-exponential force distribution of the paper (Eq. 3):
//!
//! `P(f) = f^ν exp(−|(f − b)/(2w)|^δ) / N`, `N = ∫_0^∞ f^ν exp(−|(f − b)/(2w)|^δ) df`,
//!
//! with `ν > −1` (integrable at 0), `w > 0`, `δ > 0`. `N` has no closed form
//! for `b ≠ 0`; it is computed by Gauss–Legendre quadrature split at `f = b`
//! (the kink of `|f − b|^δ`), truncated where the exponent passes 50
//! (`f = b + 2w·50^{1/δ}`), with the substitution `f = u^{1/(1+ν)}` on the
//! piece that starts at 0 to absorb the `f^ν` end-point singularity. Sums are
//! done in log space.

use crate::error::{ForcestatError, Result};
use crate::quadrature::{GaussLegendre, gl8, gl64};
use serde::{Deserialize, Serialize};

/// Exponent at which the integrand is cut: `e^{−50} ≈ 2·10⁻²²`.
const TAIL_EXPONENT: f64 = 50.0;

/// Parameters of the stretched exponential `f^ν exp(−|(f − b)/(2w)|^δ)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StretchedExp {
    /// Power-law exponent `ν > −1`.
    pub nu: f64,
    /// Shift `b` (position of the stretched-exponential centre).
    pub b: f64,
    /// Width `w > 0`.
    pub w: f64,
    /// Stretching exponent `δ > 0` (2 is a Gaussian tail).
    pub delta: f64,
}

impl StretchedExp {
    /// Validated constructor.
    ///
    /// ```
    /// use forcestat::stretched_exp::StretchedExp;
    /// // b = 0, δ = 2, ν = 1: N = (2w)² Γ(1)/2 = 2w².
    /// let p = StretchedExp::new(1.0, 0.0, 0.5, 2.0).unwrap();
    /// assert!((p.norm() - 0.5).abs() < 1e-13);
    /// assert!(StretchedExp::new(-1.5, 1.0, 0.5, 2.0).is_err());
    /// ```
    pub fn new(nu: f64, b: f64, w: f64, delta: f64) -> Result<Self> {
        let s = Self { nu, b, w, delta };
        s.validate()?;
        Ok(s)
    }

    /// Checks `ν > −1`, `w > 0`, `δ > 0`, all finite.
    pub fn validate(&self) -> Result<()> {
        let bad = |name, value, reason| {
            Err(ForcestatError::InvalidParameter {
                name,
                value,
                reason,
            })
        };
        if !(self.nu.is_finite() && self.nu > -1.0) {
            return bad(
                "nu",
                self.nu,
                "need finite nu > -1 for integrability at f = 0",
            );
        }
        if !self.b.is_finite() {
            return bad("b", self.b, "must be finite");
        }
        if !(self.w.is_finite() && self.w > 0.0) {
            return bad("w", self.w, "need finite w > 0");
        }
        if !(self.delta.is_finite() && self.delta > 0.0) {
            return bad("delta", self.delta, "need finite delta > 0");
        }
        Ok(())
    }

    /// `ln[f^ν exp(−|(f − b)/(2w)|^δ)]`; `−∞` for `f < 0`.
    pub fn ln_unnormalised(&self, f: f64) -> f64 {
        ln_g(f, self.nu, self.b, self.w, self.delta)
    }

    /// `ln N`.
    pub fn ln_norm(&self) -> f64 {
        let mut nodes = Vec::new();
        push_nodes(self.nu, self.b, self.w, self.delta, gl64(), &mut nodes);
        log_sum(&nodes, |f| self.ln_unnormalised(f))
    }

    /// Normalisation `N`.
    pub fn norm(&self) -> f64 {
        self.ln_norm().exp()
    }

    /// Density `P(f)`.
    pub fn pdf(&self, f: f64) -> f64 {
        (self.ln_unnormalised(f) - self.ln_norm()).exp()
    }

    /// Mean `∫ f P(f) df`.
    ///
    /// ```
    /// use forcestat::stretched_exp::StretchedExp;
    /// // Exponential: ν = 0, b = 0, δ = 1 → mean 2w.
    /// let p = StretchedExp::new(0.0, 0.0, 0.25, 1.0).unwrap();
    /// assert!((p.mean() - 0.5).abs() < 1e-12);
    /// ```
    pub fn mean(&self) -> f64 {
        let mut nodes = Vec::new();
        push_nodes(self.nu, self.b, self.w, self.delta, gl64(), &mut nodes);
        let l0 = log_sum(&nodes, |f| self.ln_unnormalised(f));
        let l1 = log_sum(&nodes, |f| self.ln_unnormalised(f) + f.ln());
        (l1 - l0).exp()
    }

    /// Tabulated CDF (for quantiles, sampling and the KS distance).
    pub fn cdf_table(&self) -> CdfTable {
        CdfTable::new(*self, 1024)
    }
}

/// `ln g` of the stretched exponential; shared by the fits.
#[inline]
pub(crate) fn ln_g(f: f64, nu: f64, b: f64, w: f64, delta: f64) -> f64 {
    if f < 0.0 {
        return f64::NEG_INFINITY;
    }
    let u = ((f - b) / (2.0 * w)).abs();
    let pow = if u == 0.0 {
        0.0
    } else {
        (delta * u.ln()).exp()
    };
    let lf = if nu == 0.0 { 0.0 } else { nu * f.ln() };
    lf - pow
}

/// Upper integration limit `b⁺ + 2w·50^{1/δ}`.
pub(crate) fn upper_limit(b: f64, w: f64, delta: f64) -> f64 {
    b.max(0.0) + 2.0 * w * TAIL_EXPONENT.powf(1.0 / delta)
}

/// Appends quadrature nodes `(f_i, W_i)` with `∫ h(f) g(f) df ≈ Σ W_i h(f_i) g(f_i)`
/// for `g = f^ν e^{−|(f−b)/2w|^δ}`. Pieces: `[lo, b]`, `[b⁺, s]`, `[s, hi]`.
pub(crate) fn push_nodes(
    nu: f64,
    b: f64,
    w: f64,
    delta: f64,
    gl: &GaussLegendre,
    out: &mut Vec<(f64, f64)>,
) {
    let reach = 2.0 * w * TAIL_EXPONENT.powf(1.0 / delta);
    let lo = (b - reach).max(0.0);
    let start = b.max(0.0);
    let hi = start + reach;
    let split = start + 0.25 * reach;
    let mut pieces = [(0.0, 0.0); 3];
    let mut np = 0;
    if b > lo {
        pieces[np] = (lo, b);
        np += 1;
    }
    pieces[np] = (start, split);
    pieces[np + 1] = (split, hi);
    np += 2;
    for &(a, c) in &pieces[..np] {
        if a == 0.0 {
            push_from_zero(nu, c, gl, out);
        } else {
            out.extend(gl.mapped(a, c));
        }
    }
}

/// Nodes for `[0, c]` with `f = u^{1/(1+ν)}`, so `f^ν df = du/(1+ν)`. The
/// `u` range is graded geometrically towards 0 because `ln f` (in the
/// gradient) and, for `b ≤ 0`, the exponent are singular there.
fn push_from_zero(nu: f64, c: f64, gl: &GaussLegendre, out: &mut Vec<(f64, f64)>) {
    const GRADING: [f64; 6] = [0.0, 2.56e-6, 6.4e-5, 1.6e-3, 0.04, 1.0];
    let p = 1.0 / (1.0 + nu);
    let umax = c.powf(1.0 + nu);
    for e in GRADING.windows(2) {
        for (u, wu) in gl.mapped(e[0] * umax, e[1] * umax) {
            let f = u.powf(p);
            // W g(f) must equal wu/(1+ν) e^{...}; g carries f^ν, so divide it out.
            out.push((f, wu * p * f.powf(-nu)));
        }
    }
}

/// `ln Σ W_i exp(l(f_i))`, stable in log space.
pub(crate) fn log_sum(nodes: &[(f64, f64)], l: impl Fn(f64) -> f64) -> f64 {
    let vals: Vec<f64> = nodes.iter().map(|&(f, _)| l(f)).collect();
    let m = vals.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return m;
    }
    let s: f64 = nodes
        .iter()
        .zip(&vals)
        .map(|(&(_, wt), &v)| wt * (v - m).exp())
        .sum();
    m + s.ln()
}

/// A tabulated CDF of a stretched exponential: cumulative Gauss–Legendre
/// masses on a grid (with `b` as a grid point), cubic Hermite interpolation
/// with the density as derivative, and `C(f) ∝ f^{1+ν}` in the first cell.
#[derive(Clone, Debug)]
pub struct CdfTable {
    params: StretchedExp,
    x: Vec<f64>,
    c: Vec<f64>,
    p: Vec<f64>,
}

impl CdfTable {
    /// Builds a table with about `cells` cells.
    pub fn new(params: StretchedExp, cells: usize) -> Self {
        let cells = cells.max(8);
        let hi = upper_limit(params.b, params.w, params.delta);
        let mut x: Vec<f64> = (0..=cells).map(|i| hi * i as f64 / cells as f64).collect();
        if params.b > 0.0 && params.b < hi {
            x.push(params.b);
            x.sort_by(f64::total_cmp);
            x.dedup();
        }
        let ln_n = params.ln_norm();
        let dens = |f: f64| (params.ln_unnormalised(f) - ln_n).exp();
        let mut c = vec![0.0; x.len()];
        let mut first = Vec::new();
        push_from_zero(params.nu, x[1], gl64(), &mut first);
        c[1] = first.iter().map(|&(f, wt)| wt * dens(f)).sum();
        for i in 1..x.len() - 1 {
            c[i + 1] = c[i] + gl8().integrate(x[i], x[i + 1], dens);
        }
        let total = *c.last().unwrap_or(&1.0);
        for v in &mut c {
            *v /= total;
        }
        let p = x.iter().map(|&f| dens(f) / total).collect();
        Self { params, x, c, p }
    }

    /// The distribution tabulated.
    pub fn params(&self) -> StretchedExp {
        self.params
    }

    /// `C(f) = ∫_0^f P`.
    pub fn cdf(&self, f: f64) -> f64 {
        if f <= 0.0 {
            return 0.0;
        }
        let last = self.x.len() - 1;
        if f >= self.x[last] {
            return 1.0;
        }
        let i = self.x.partition_point(|&v| v <= f) - 1;
        if i == 0 {
            return self.c[1] * (f / self.x[1]).powf(1.0 + self.params.nu);
        }
        self.hermite(i, f)
    }

    fn hermite(&self, i: usize, f: f64) -> f64 {
        let (x0, x1) = (self.x[i], self.x[i + 1]);
        let h = x1 - x0;
        let t = (f - x0) / h;
        let (t2, t3) = (t * t, t * t * t);
        (2.0 * t3 - 3.0 * t2 + 1.0) * self.c[i]
            + (t3 - 2.0 * t2 + t) * h * self.p[i]
            + (-2.0 * t3 + 3.0 * t2) * self.c[i + 1]
            + (t3 - t2) * h * self.p[i + 1]
    }

    /// Quantile `C⁻¹(u)` for `u ∈ [0, 1]`.
    pub fn quantile(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        let last = self.x.len() - 1;
        if u >= self.c[last] {
            return self.x[last];
        }
        if u < self.c[1] {
            return self.x[1] * (u / self.c[1]).powf(1.0 / (1.0 + self.params.nu));
        }
        let i = (self.c.partition_point(|&v| v <= u) - 1).clamp(1, last - 1);
        let (mut a, mut b) = (self.x[i], self.x[i + 1]);
        for _ in 0..60 {
            let m = 0.5 * (a + b);
            if self.hermite(i, m) < u {
                a = m;
            } else {
                b = m;
            }
        }
        0.5 * (a + b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// With b = 0: N = (2w)^{ν+1} Γ((ν+1)/δ)/δ. Pairs chosen so Γ is 1 or √π.
    #[test]
    fn norm_matches_closed_form_at_b_zero() {
        let sqrt_pi = std::f64::consts::PI.sqrt();
        for &(nu, delta, gamma) in &[
            (1.0, 2.0, 1.0),
            (0.0, 2.0, sqrt_pi),
            (0.5, 1.5, 1.0),
            (2.0, 1.5, 1.0),
            (0.0, 1.0, 1.0),
            (-0.5, 1.0, sqrt_pi),
        ] {
            let w = 0.37;
            let p = StretchedExp::new(nu, 0.0, w, delta).unwrap();
            let exact = (2.0 * w).powf(nu + 1.0) * gamma / delta;
            assert!(
                (p.norm() / exact - 1.0).abs() < 1e-11,
                "{nu} {delta}: {} vs {exact}",
                p.norm()
            );
        }
    }

    #[test]
    fn gaussian_norm_with_shift_matches_erf_free_identity() {
        // ν = 0, δ = 2: N(b) + N(−b) = 2w√π (the two halves of the Gaussian).
        let w = 0.3;
        let a = StretchedExp::new(0.0, 0.7, w, 2.0).unwrap().norm();
        let b = StretchedExp::new(0.0, -0.7, w, 2.0).unwrap().norm();
        assert!(((a + b) / (2.0 * w * std::f64::consts::PI.sqrt()) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn cdf_table_is_consistent_with_pdf_and_quantiles_invert() {
        let p = StretchedExp::new(0.3, 0.8, 0.35, 1.7).unwrap();
        let t = p.cdf_table();
        let direct = gl64().integrate(0.0, 0.8, |f| p.pdf(f));
        assert!(
            (t.cdf(0.8) - direct).abs() < 1e-6,
            "{} {direct}",
            t.cdf(0.8)
        );
        for &u in &[1e-4, 0.1, 0.5, 0.9, 0.9999] {
            assert!((t.cdf(t.quantile(u)) - u).abs() < 1e-12);
        }
    }
}
