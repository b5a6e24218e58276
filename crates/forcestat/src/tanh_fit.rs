//! Fits across states: `y = m tanh(γ/γ₀)` for `τ/p(γ)` (paper: `m ≈ 0.167`,
//! `γ₀ ≈ 0.005`) and `a_b(γ)` (paper: `a_b = m tanh(nγ)`, `m ≈ 0.51`,
//! `n ≈ 124.5`, i.e. `γ₀ = 1/n`), by Levenberg–Marquardt least squares in
//! `(m, ln γ₀)`. Without per-point errors, the covariance is scaled by the
//! residual variance `χ²/dof`.

use crate::error::{ForcestatError, Result};
use crate::linalg::invert;
use serde::{Deserialize, Serialize};

/// Result of a tanh fit.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TanhFit {
    /// Saturation value `m`.
    pub m: f64,
    /// Strain scale `γ₀`.
    pub gamma0: f64,
    /// Rate `n = 1/γ₀` (the paper's form for `a_b`).
    pub rate: f64,
    /// σ(m).
    pub m_err: f64,
    /// σ(γ₀).
    pub gamma0_err: f64,
    /// σ(n).
    pub rate_err: f64,
    /// Weighted `χ²` (residual sum of squares when no σ is given).
    pub chi2: f64,
    /// Degrees of freedom `points − 2`.
    pub dof: usize,
    /// `χ²/dof`.
    pub chi2_per_dof: f64,
    /// Root mean square residual (unweighted).
    pub residual_rms: f64,
    /// LM iterations.
    pub iterations: usize,
    /// True if the relative step fell below 1e-12 or no step lowers χ².
    pub converged: bool,
    /// Smallest nonzero |x| of the data (the first strain step).
    pub x_first: f64,
    /// Largest |x| of the data.
    pub x_last: f64,
    /// Number of points with |x| ≥ γ₀ (in the saturation).
    pub saturated_points: usize,
}

/// The fewest points a tanh fit must have to count as determined
/// ([`TanhFit::determined`]).
pub const MIN_TANH_POINTS: usize = 5;

/// The fewest points with |x| ≥ γ₀ a tanh fit must have to count as
/// determined: the data must span the saturation, not just touch it.
pub const MIN_SATURATED_POINTS: usize = 2;

impl TanhFit {
    /// Whether the data determine both parameters, and if not, why:
    ///
    /// - m and γ₀ are numbers (not NaN), and their errors finite;
    /// - γ₀ ≤ x_last: the data reach tanh(1) ≈ 76 % of the saturation m
    ///   (otherwise they are nearly linear, y ≈ (m/γ₀) x, and only m/γ₀ is
    ///   determined: m runs off to absurd values);
    /// - at least [`MIN_TANH_POINTS`] points, and at least
    ///   [`MIN_SATURATED_POINTS`] of them at |x| ≥ γ₀ (the data span the
    ///   saturation: no "saturates at 12.28" from a few points of a rise);
    /// - γ₀ ≥ x_first: the rise is resolved by at least one point below
    ///   saturation (otherwise the data are a step and γ₀ is any value
    ///   below the first strain);
    /// - the fit converged.
    ///
    /// ```
    /// // Data that stop long before saturating: only the slope is known.
    /// let x: Vec<f64> = (0..11).map(|i| i as f64 * 5e-4).collect();
    /// let y: Vec<f64> = x.iter().map(|g| 0.2 * (g / 0.5).tanh()).collect();
    /// let fit = forcestat::tanh_fit::fit_tanh(&x, &y, None).unwrap();
    /// assert!(fit.determined().unwrap_err().contains("does not saturate"));
    /// ```
    pub fn determined(&self) -> std::result::Result<(), String> {
        if self.m.is_nan() || self.gamma0.is_nan() {
            return Err(format!(
                "parameters not defined (m = {}, γ₀ = {})",
                self.m, self.gamma0
            ));
        }
        if self.gamma0 > self.x_last {
            return Err(format!(
                "does not saturate within the data: γ₀ = {:.4e} exceeds the largest x = {:.4e} \
                 (only m/γ₀ = {:.4e} is determined)",
                self.gamma0,
                self.x_last,
                self.m / self.gamma0
            ));
        }
        if self.gamma0 < self.x_first {
            return Err(format!(
                "the rise is not resolved: γ₀ = {:.4e} is below the first nonzero x = {:.4e}",
                self.gamma0, self.x_first
            ));
        }
        if self.dof + 2 < MIN_TANH_POINTS {
            return Err(format!(
                "only {} points: a fit across states needs at least {MIN_TANH_POINTS}",
                self.dof + 2
            ));
        }
        if self.saturated_points < MIN_SATURATED_POINTS {
            return Err(format!(
                "the data do not span the saturation: {} points at γ ≥ γ₀ = {:.4e}, at least {MIN_SATURATED_POINTS} needed",
                self.saturated_points, self.gamma0
            ));
        }
        if !(self.m_err.is_finite() && self.gamma0_err.is_finite()) {
            return Err(format!(
                "parameters not determined (σ(m) = {}, σ(γ₀) = {})",
                self.m_err, self.gamma0_err
            ));
        }
        if !self.converged {
            return Err(format!(
                "did not converge in {} iterations",
                self.iterations
            ));
        }
        Ok(())
    }

    /// [`TanhFit::determined`] as a bool.
    pub fn is_determined(&self) -> bool {
        self.determined().is_ok()
    }
}

/// Fits `y = m tanh(x/γ₀)` to points `(x, y)` with optional standard errors.
///
/// ```
/// let x: Vec<f64> = (0..40).map(|i| i as f64 * 5e-4).collect();
/// let y: Vec<f64> = x.iter().map(|g| 0.167 * (g / 0.005).tanh()).collect();
/// let fit = forcestat::tanh_fit::fit_tanh(&x, &y, None).unwrap();
/// assert!((fit.m - 0.167).abs() < 1e-10);
/// assert!((fit.gamma0 - 0.005).abs() < 1e-12);
/// ```
pub fn fit_tanh(x: &[f64], y: &[f64], sigma: Option<&[f64]>) -> Result<TanhFit> {
    check_points(x, y, sigma)?;
    let xmax = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if xmax == 0.0 {
        return Err(ForcestatError::InvalidParameter {
            name: "x",
            value: 0.0,
            reason: "need some x ≠ 0 to fit a strain scale",
        });
    }
    let model = TanhModel {
        x,
        y,
        wts: match sigma {
            Some(s) => s.iter().map(|v| 1.0 / v).collect(),
            None => vec![1.0; x.len()],
        },
    };
    let lm = levenberg_marquardt(&model, starting_point(x, y, xmax));
    Ok(summarise(&model, &lm, sigma.is_some(), xmax))
}

/// Equal lengths, finite points, positive finite σ, at least 3 points.
fn check_points(x: &[f64], y: &[f64], sigma: Option<&[f64]>) -> Result<()> {
    if x.len() != y.len() {
        return Err(ForcestatError::LengthMismatch {
            field: "y",
            expected: x.len(),
            got: y.len(),
        });
    }
    if let Some(s) = sigma {
        if s.len() != x.len() {
            return Err(ForcestatError::LengthMismatch {
                field: "sigma",
                expected: x.len(),
                got: s.len(),
            });
        }
        if let Some(i) = s.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(ForcestatError::InvalidPoint {
                fit: "tanh fit",
                index: i,
                field: "sigma",
                value: s[i],
                reason: "standard errors must be finite and > 0",
            });
        }
    }
    for (i, (&a, &b)) in x.iter().zip(y).enumerate() {
        if !(a.is_finite() && b.is_finite()) {
            return Err(ForcestatError::InvalidPoint {
                fit: "tanh fit",
                index: i,
                field: if a.is_finite() { "y" } else { "x" },
                value: if a.is_finite() { b } else { a },
                reason: "not finite",
            });
        }
    }
    if x.len() < 3 {
        return Err(ForcestatError::TooFewSamples {
            what: "tanh fit",
            needed: 3,
            got: x.len(),
        });
    }
    Ok(())
}

/// The start (m, ln γ₀): m from the largest |y|, γ₀ where |y| first
/// reaches tanh(1) m (or 0.3 of the largest |x|).
fn starting_point(x: &[f64], y: &[f64], xmax: f64) -> [f64; 2] {
    let (imax, _) = y.iter().enumerate().fold((0, 0.0f64), |(bi, bv), (i, v)| {
        if v.abs() > bv { (i, v.abs()) } else { (bi, bv) }
    });
    let m0 = y[imax];
    let g0 = x
        .iter()
        .zip(y)
        .filter(|(_, v)| v.abs() >= 0.76 * m0.abs())
        .map(|(a, _)| a.abs())
        .fold(f64::INFINITY, f64::min);
    [
        m0,
        if g0.is_finite() && g0 > 0.0 {
            g0
        } else {
            0.3 * xmax
        }
        .ln(),
    ]
}

/// The weighted model y ≈ m tanh(x/γ₀) in the parameters (m, ln γ₀).
struct TanhModel<'a> {
    x: &'a [f64],
    y: &'a [f64],
    /// 1/σ per point (1 without σ).
    wts: Vec<f64>,
}

impl TanhModel<'_> {
    /// Weighted residuals and their Jacobian at `p`.
    fn residuals(&self, p: &[f64; 2]) -> (Vec<f64>, Vec<[f64; 2]>) {
        let (x, y, wts) = (self.x, self.y, &self.wts);
        let g0 = p[1].exp();
        let mut r = Vec::with_capacity(x.len());
        let mut j = Vec::with_capacity(x.len());
        for i in 0..x.len() {
            let t = x[i] / g0;
            let th = t.tanh();
            r.push(wts[i] * (y[i] - p[0] * th));
            let sech2 = 1.0 - th * th;
            j.push([-wts[i] * th, wts[i] * p[0] * sech2 * t]);
        }
        (r, j)
    }
}

/// Where Levenberg–Marquardt ended.
struct LmResult {
    p: [f64; 2],
    j: Vec<[f64; 2]>,
    cost: f64,
    iterations: usize,
    converged: bool,
}

fn sum_of_squares(r: &[f64]) -> f64 {
    r.iter().map(|v| v * v).sum::<f64>()
}

/// Levenberg–Marquardt from `p` (at most 500 steps, 30 damping increases
/// per step): converged when the relative step falls below 1e-12 or no
/// step lowers χ².
fn levenberg_marquardt(model: &TanhModel<'_>, mut p: [f64; 2]) -> LmResult {
    let mut lambda = 1e-3;
    let (mut r, mut j) = model.residuals(&p);
    let mut cost = sum_of_squares(&r);
    let mut iterations = 0;
    let mut converged = false;
    for it in 0..500 {
        iterations = it + 1;
        let mut a = [[0.0; 2]; 2];
        let mut g = [0.0; 2];
        for (ri, ji) in r.iter().zip(&j) {
            for k in 0..2 {
                g[k] += ji[k] * ri;
                for l in 0..2 {
                    a[k][l] += ji[k] * ji[l];
                }
            }
        }
        let mut improved = false;
        for _ in 0..30 {
            let m = [
                [a[0][0] * (1.0 + lambda), a[0][1]],
                [a[1][0], a[1][1] * (1.0 + lambda)],
            ];
            let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
            if det == 0.0 || !det.is_finite() {
                lambda *= 10.0;
                continue;
            }
            let step = [
                -(m[1][1] * g[0] - m[0][1] * g[1]) / det,
                -(-m[1][0] * g[0] + m[0][0] * g[1]) / det,
            ];
            let trial = [p[0] + step[0], p[1] + step[1]];
            let (rt, jt) = model.residuals(&trial);
            let ct = sum_of_squares(&rt);
            if ct.is_finite() && ct <= cost {
                let rel = (step[0] / (p[0].abs() + 1e-300)).abs().max(step[1].abs());
                p = trial;
                r = rt;
                j = jt;
                cost = ct;
                lambda = (lambda * 0.3).max(1e-12);
                improved = true;
                if rel < 1e-12 {
                    converged = true;
                }
                break;
            }
            lambda *= 10.0;
        }
        if converged || !improved {
            converged = converged || !improved;
            break;
        }
    }
    LmResult {
        p,
        j,
        cost,
        iterations,
        converged,
    }
}

/// The fit with its covariance (scaled by χ²/dof without σ) and goodness.
fn summarise(model: &TanhModel<'_>, lm: &LmResult, weighted: bool, xmax: f64) -> TanhFit {
    let (x, y, p, cost) = (model.x, model.y, lm.p, lm.cost);
    let dof = x.len() - 2;
    let mut jtj = vec![vec![0.0; 2]; 2];
    for ji in &lm.j {
        for k in 0..2 {
            for l in 0..2 {
                jtj[k][l] += ji[k] * ji[l];
            }
        }
    }
    let scale = if weighted { 1.0 } else { cost / dof as f64 };
    let cov = invert(&jtj).unwrap_or_else(|| vec![vec![f64::NAN; 2]; 2]);
    let g0 = p[1].exp();
    let m_err = (cov[0][0] * scale).sqrt();
    let lg_err = (cov[1][1] * scale).sqrt();
    let rms = (x
        .iter()
        .zip(y)
        .map(|(a, b)| (b - p[0] * (a / g0).tanh()).powi(2))
        .sum::<f64>()
        / x.len() as f64)
        .sqrt();
    TanhFit {
        m: p[0],
        gamma0: g0,
        rate: 1.0 / g0,
        m_err,
        gamma0_err: g0 * lg_err,
        rate_err: lg_err / g0,
        chi2: cost,
        dof,
        chi2_per_dof: cost / dof as f64,
        residual_rms: rms,
        iterations: lm.iterations,
        converged: lm.converged,
        x_first: x
            .iter()
            .map(|v| v.abs())
            .filter(|&v| v > 0.0)
            .fold(f64::INFINITY, f64::min),
        x_last: xmax,
        saturated_points: x.iter().filter(|v| v.abs() >= g0).count(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr_free_normal as normal;

    /// Box–Muller normal deviates (rand 0.9 without rand_distr).
    mod rand_distr_free_normal {
        use rand::Rng;
        pub fn draw<R: Rng>(rng: &mut R) -> f64 {
            let u1: f64 = 1.0 - rng.random::<f64>();
            let u2: f64 = rng.random();
            (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        }
    }

    /// Exact tanh data: determined with enough points spanning the
    /// saturation, refused with too few points or too few saturated ones.
    #[test]
    fn determined_needs_enough_points_spanning_the_saturation() {
        let (m, g0) = (0.2, 0.0035);
        let fit_of = |x: &[f64]| {
            let y: Vec<f64> = x.iter().map(|g| m * (g / g0).tanh()).collect();
            fit_tanh(x, &y, None).unwrap()
        };
        let wide: Vec<f64> = (0..12).map(|i| i as f64 * 1e-3).collect();
        let fit = fit_of(&wide);
        assert!(fit.determined().is_ok(), "{fit:?}");
        assert_eq!(fit.saturated_points, 8);
        // Four points spanning the saturation: too few.
        let e = fit_of(&[0.0, 2e-3, 6e-3, 1e-2]).determined().unwrap_err();
        assert!(e.contains("only 4 points"), "{e}");
        // Seven points, one of them at γ ≥ γ₀.
        let x: Vec<f64> = (0..7).map(|i| i as f64 * 6e-4).collect();
        let fit = fit_of(&x);
        assert_eq!(fit.saturated_points, 1, "{fit:?}");
        let e = fit.determined().unwrap_err();
        assert!(e.contains("do not span the saturation"), "{e}");
    }

    /// Noisy series with the paper's values; tolerance 4 reported σ, and the
    /// reported σ must match the scatter over 40 seeded repetitions (±35%).
    #[test]
    fn recovers_m_and_gamma0_from_noisy_series() {
        for &(m, g0, noise) in &[(0.167, 0.005, 0.004), (0.51, 1.0 / 124.5, 0.01)] {
            let x: Vec<f64> = (0..60).map(|i| i as f64 * 3e-4).collect();
            let mut ms = vec![];
            let mut errs = vec![];
            for seed in 0..40 {
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
                let y: Vec<f64> = x
                    .iter()
                    .map(|g| m * (g / g0).tanh() + noise * normal::draw(&mut rng))
                    .collect();
                let fit = fit_tanh(&x, &y, Some(&vec![noise; x.len()])).unwrap();
                assert!(fit.converged);
                assert!((fit.m - m).abs() < 4.0 * fit.m_err, "{fit:?}");
                assert!((fit.gamma0 - g0).abs() < 4.0 * fit.gamma0_err, "{fit:?}");
                ms.push(fit.m);
                errs.push(fit.m_err);
            }
            let mean = ms.iter().sum::<f64>() / 40.0;
            let sd = (ms.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 39.0).sqrt();
            let rep = errs.iter().sum::<f64>() / 40.0;
            assert!(
                (sd / rep - 1.0).abs() < 0.35,
                "scatter {sd} vs reported {rep}"
            );
        }
    }

    /// Synthetic series with known γ₀ on the paper's strain grid
    /// (Δγ = 5e-4 up to 0.03): only those that resolve the rise and reach
    /// saturation are determined.
    #[test]
    fn a_fit_is_determined_only_when_the_data_resolve_the_rise_and_saturate() {
        let x: Vec<f64> = (0..=60).map(|i| i as f64 * 5e-4).collect();
        let series = |g0: f64| -> Vec<f64> { x.iter().map(|g| 0.16 * (g / g0).tanh()).collect() };
        for g0 in [0.002, 0.005, 0.01, 0.02] {
            let fit = fit_tanh(&x, &series(g0), None).unwrap();
            assert!(fit.is_determined(), "γ₀ = {g0}: {:?}", fit.determined());
            assert!((fit.gamma0 - g0).abs() < 1e-8 * g0, "{fit:?}");
        }
        // Far from saturating: τ/p ≈ (m/γ₀) γ, m is not measured.
        for g0 in [0.1, 1.0, 10.0] {
            let fit = fit_tanh(&x, &series(g0), None).unwrap();
            let reason = fit.determined().unwrap_err();
            assert!(reason.contains("does not saturate"), "γ₀ = {g0}: {reason}");
        }
        // A step: saturated from the first nonzero strain on.
        let step: Vec<f64> = x
            .iter()
            .map(|&g| if g > 0.0 { 0.16 } else { 0.0 })
            .collect();
        let fit = fit_tanh(&x, &step, None).unwrap();
        let reason = fit.determined().unwrap_err();
        assert!(reason.contains("not resolved"), "{reason}: {fit:?}");
    }

    #[test]
    fn rejects_bad_input() {
        assert!(fit_tanh(&[0.0, 1.0], &[0.0, 1.0], None).is_err());
        assert!(fit_tanh(&[0.0, 1.0, 2.0], &[0.0, 1.0], None).is_err());
        let e = fit_tanh(&[0.0, 1.0, 2.0], &[0.0, f64::NAN, 1.0], None).unwrap_err();
        assert!(
            matches!(
                e,
                ForcestatError::InvalidPoint {
                    fit: "tanh fit",
                    index: 1,
                    field: "y",
                    ..
                }
            ),
            "{e}"
        );
        let e = fit_tanh(&[0.0, 1.0, 2.0], &[0.0, 0.5, 1.0], Some(&[1.0, 0.0, 1.0])).unwrap_err();
        assert!(
            e.to_string().starts_with("tanh fit: point 1: `sigma`"),
            "{e}"
        );
    }
}
