//! Gauss–Legendre quadrature (nodes by Newton iteration on `P_n`), used for
//! every normalisation integral. Integrals of the stretched exponential are
//! split at `f = b`, where `|f − b|^δ` has a kink for non-integer `δ`.

use crate::error::{ForcestatError, Result};
use std::f64::consts::PI;
use std::sync::OnceLock;

/// An `n`-point Gauss–Legendre rule on `[−1, 1]`.
#[derive(Clone, Debug)]
pub struct GaussLegendre {
    nodes: Vec<f64>,
    weights: Vec<f64>,
}

impl GaussLegendre {
    /// Builds the rule; exact for polynomials of degree `≤ 2n − 1`.
    ///
    /// ```
    /// let gl = forcestat::quadrature::GaussLegendre::new(8).unwrap();
    /// // ∫_0^2 x^15 dx = 2^16/16, exact for n = 8.
    /// let v = gl.integrate(0.0, 2.0, |x| x.powi(15));
    /// assert!((v / 4096.0 - 1.0).abs() < 1e-14);
    /// ```
    pub fn new(n: usize) -> Result<Self> {
        if n == 0 || n > 1000 {
            return Err(ForcestatError::InvalidParameter {
                name: "n",
                value: n as f64,
                reason: "Gauss-Legendre order must be in 1..=1000",
            });
        }
        let mut nodes = vec![0.0; n];
        let mut weights = vec![0.0; n];
        for i in 0..n.div_ceil(2) {
            // Tricomi's initial guess, then Newton on P_n.
            let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=n {
                    let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                    p0 = p1;
                    p1 = p2;
                }
                if n == 1 {
                    p0 = 1.0;
                    p1 = x;
                }
                dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                let dx = p1 / dp;
                x -= dx;
                if dx.abs() < 1e-16 {
                    break;
                }
            }
            let w = 2.0 / ((1.0 - x * x) * dp * dp);
            nodes[i] = -x;
            nodes[n - 1 - i] = x;
            weights[i] = w;
            weights[n - 1 - i] = w;
        }
        if n % 2 == 1 {
            nodes[n / 2] = 0.0;
        }
        Ok(Self { nodes, weights })
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Always false (a rule has at least one node).
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// `(x, w)` pairs mapped to `[a, b]`.
    pub fn mapped(&self, a: f64, b: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
        let h = 0.5 * (b - a);
        let c = 0.5 * (b + a);
        self.nodes
            .iter()
            .zip(&self.weights)
            .map(move |(x, w)| (c + h * x, h * w))
    }

    /// `∫_a^b f(x) dx`.
    pub fn integrate(&self, a: f64, b: f64, f: impl Fn(f64) -> f64) -> f64 {
        self.mapped(a, b).map(|(x, w)| w * f(x)).sum()
    }
}

/// Shared 64-point rule (normalisation integrals of the per-bin fits).
pub(crate) fn gl64() -> &'static GaussLegendre {
    static R: OnceLock<GaussLegendre> = OnceLock::new();
    R.get_or_init(|| GaussLegendre::new(64).expect("64 is a valid order"))
}

/// Shared 32-point rule (joint fit, α integrals).
pub(crate) fn gl32() -> &'static GaussLegendre {
    static R: OnceLock<GaussLegendre> = OnceLock::new();
    R.get_or_init(|| GaussLegendre::new(32).expect("32 is a valid order"))
}

/// Shared 8-point rule (table cells).
pub(crate) fn gl8() -> &'static GaussLegendre {
    static R: OnceLock<GaussLegendre> = OnceLock::new();
    R.get_or_init(|| GaussLegendre::new(8).expect("8 is a valid order"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_sum_to_two_and_integrate_known_functions() {
        for n in [1, 2, 5, 8, 32, 64, 101] {
            let gl = GaussLegendre::new(n).unwrap();
            let s: f64 = gl.weights.iter().sum();
            assert!((s - 2.0).abs() < 1e-13, "n={n}: {s}");
        }
        let gl = gl64();
        let v = gl.integrate(0.0, PI, f64::sin);
        assert!((v - 2.0).abs() < 1e-14);
        let v = gl.integrate(0.0, 10.0, |x| (-x).exp());
        assert!((v - (1.0 - (-10.0f64).exp())).abs() < 1e-14);
    }
}
