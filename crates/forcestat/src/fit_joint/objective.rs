//! The joint model's negative log-likelihood per contact in the internal
//! coordinates `x = (ln(1+ν), ρ = b/w, ln(δ−1), c = a_b cos 2θ_b,
//! s = a_b sin 2θ_b)`, with `w` fixed by the first-moment constraint
//! (`w = target/m̂(x)`, `m̂` the model mean at `w = 1`), its analytic
//! gradient and the per-contact scores that the robust covariances need.
//!
//! Per contact `i` (force `f_i`, `h_i = 1 + c cos 2α_i + s sin 2α_i`,
//! `u_i = f_i/(2w) − ρh_i/2`):
//!
//! `ℓ_i = −ν ln f_i + |u_i|^δ + (ν+1) ln w + ln N₁(x)`,
//!
//! `N₁` the normalisation at `w = 1` (scale invariance: `N = w^{ν+1} N₁`).

use crate::fit_bin::pow_terms;
use crate::joint::{ALPHA_NODES, JointParams};
use crate::optimize::Objective;
use crate::quadrature::gl32;
use crate::sample::fold_angle;
use crate::stretched_exp::push_nodes;
use rayon::prelude::*;
use std::f64::consts::PI;

/// Contacts per chunk of the likelihood's parallel sums. The chunks and
/// the order in which their partial sums are added are fixed, so the sums
/// do not depend on the number of threads; up to `CHUNK` contacts they are
/// one sequential pass.
const CHUNK: usize = 1 << 15;

/// Number of internal coordinates.
pub(crate) const DIM: usize = 5;

/// Index of ln(1+ν) in the internal coordinates.
pub(crate) const NU: usize = 0;
/// Index of ρ = b/w.
pub(crate) const RHO: usize = 1;
/// Index of ln(δ − 1).
pub(crate) const DELTA: usize = 2;

/// The contacts of one fit and the imposed mean.
pub(crate) struct JointObjective {
    pub(crate) f: Vec<f64>,
    cos2: Vec<f64>,
    sin2: Vec<f64>,
    mean_ln_f: f64,
    pub(crate) target: f64,
}

/// Model moments at `w = 1`.
pub(crate) struct ModelMoments {
    ln_norm1: f64,
    mean1: f64,
    /// `E[∂_k ln g]` for k = ν, ρ, δ, c, s.
    e_d: [f64; DIM],
    /// `∂ ln m̂/∂k`.
    dln_mean: [f64; DIM],
}

/// `(ν, ρ, δ, c, s)` of internal coordinates.
pub(crate) fn nat(x: &[f64]) -> (f64, f64, f64, f64, f64) {
    (x[0].exp() - 1.0, x[1], 1.0 + x[2].exp(), x[3], x[4])
}

/// Internal coordinates of `p` (δ clamped just above 1).
pub(crate) fn internal(p: &JointParams) -> Vec<f64> {
    vec![
        (1.0 + p.nu).ln(),
        p.b / p.w,
        (p.delta - 1.0).max(1e-3).ln(),
        p.a_b * (2.0 * p.theta_b).cos(),
        p.a_b * (2.0 * p.theta_b).sin(),
    ]
}

/// What one contact contributes: `|u|^δ` and the sample parts of the
/// gradient at fixed `w` (`ds`), and `∂|u|^δ/∂w`.
struct SampleTerms {
    p: f64,
    ds: [f64; DIM],
    d_w: f64,
}

impl JointObjective {
    /// The objective of the contacts `f` (f > 0) at folded orientations
    /// `alpha`, with first moment fixed to `target`.
    pub(crate) fn new(f: Vec<f64>, alpha: &[f64], target: f64) -> JointObjective {
        JointObjective {
            mean_ln_f: f.iter().map(|v| v.ln()).sum::<f64>() / f.len() as f64,
            cos2: alpha.iter().map(|a| (2.0 * a).cos()).collect(),
            sin2: alpha.iter().map(|a| (2.0 * a).sin()).collect(),
            f,
            target,
        }
    }

    /// Number of contacts.
    pub(crate) fn len(&self) -> usize {
        self.f.len()
    }

    pub(crate) fn moments(&self, x: &[f64]) -> ModelMoments {
        let (nu, rho, delta, c, s) = nat(x);
        let m_alpha = ALPHA_NODES;
        // First pass: log integrand, for a global maximum.
        let mut per_alpha = Vec::with_capacity(m_alpha);
        let mut nodes = Vec::with_capacity(m_alpha * 80);
        for j in 0..m_alpha {
            let a = PI * j as f64 / m_alpha as f64;
            let (s2, c2) = (2.0 * a).sin_cos();
            let h = 1.0 + c * c2 + s * s2;
            let beta = rho * h;
            let start = nodes.len();
            push_nodes(nu, beta, 1.0, delta, gl32(), &mut nodes);
            per_alpha.push((start, nodes.len(), h, c2, s2, beta));
        }
        let mut mx = f64::NEG_INFINITY;
        // Per node: ln f, the log integrand, and |u|^δ's terms (kept for
        // the second pass).
        let mut lv = Vec::with_capacity(nodes.len());
        for &(start, end, _, _, _, beta) in &per_alpha {
            for &(f, _) in &nodes[start..end] {
                let terms = pow_terms(0.5 * (f - beta), delta);
                let ln_f = f.ln();
                let l = nu * ln_f - terms.0;
                mx = mx.max(l);
                lv.push((ln_f, l, terms));
            }
        }
        let (mut z, mut m1) = (0.0, 0.0);
        let mut a_k = [0.0; DIM];
        let mut b_k = [0.0; DIM];
        for &(start, end, h, c2, s2, _) in &per_alpha {
            for i in start..end {
                let (f, wt) = nodes[i];
                let (ln_f, l, (_, pl, d)) = lv[i];
                let g = wt * (l - mx).exp();
                let dk = [
                    ln_f,
                    0.5 * d * h,
                    -pl,
                    0.5 * d * rho * c2,
                    0.5 * d * rho * s2,
                ];
                z += g;
                m1 += g * f;
                for k in 0..DIM {
                    a_k[k] += g * dk[k];
                    b_k[k] += g * f * dk[k];
                }
            }
        }
        let mut e_d = [0.0; DIM];
        let mut dln_mean = [0.0; DIM];
        for k in 0..DIM {
            e_d[k] = a_k[k] / z;
            dln_mean[k] = b_k[k] / m1 - a_k[k] / z;
        }
        ModelMoments {
            ln_norm1: mx + z.ln() + (2.0 * PI / m_alpha as f64).ln(),
            mean1: m1 / z,
            e_d,
            dln_mean,
        }
    }

    /// The natural parameters at `x` (`w` from the constraint).
    pub(crate) fn params(&self, x: &[f64]) -> JointParams {
        let mm = self.moments(x);
        let (nu, rho, delta, c, s) = nat(x);
        let w = self.target / mm.mean1;
        JointParams {
            nu,
            b: rho * w,
            w,
            delta,
            a_b: c.hypot(s),
            theta_b: fold_angle(0.5 * s.atan2(c)),
        }
    }

    #[inline]
    fn sample(&self, i: usize, x: &(f64, f64, f64, f64, f64), w: f64) -> SampleTerms {
        let &(_, rho, delta, c, s) = x;
        let f = self.f[i];
        let inv2w = 0.5 / w;
        let h = 1.0 + c * self.cos2[i] + s * self.sin2[i];
        let u = f * inv2w - 0.5 * rho * h;
        let (p, pl, d) = pow_terms(u, delta);
        SampleTerms {
            p,
            ds: [
                -f.ln(),
                -0.5 * d * h,
                pl,
                -0.5 * rho * d * self.cos2[i],
                -0.5 * rho * d * self.sin2[i],
            ],
            d_w: -d * f * inv2w / w,
        }
    }

    /// The per-contact gradients `∂ℓ_i/∂x` (their mean is the gradient of
    /// [`Objective::eval`]); the scores of the robust covariances.
    pub(crate) fn scores(&self, x: &[f64]) -> Vec<[f64; DIM]> {
        self.per_contact(x).1
    }

    /// Every contact's `ℓ_i = −ln P(f_i, α_i)` (the density normalised over
    /// `[0, 2π) × [0, ∞)`) and its gradient `∂ℓ_i/∂x`.
    pub(crate) fn per_contact(&self, x: &[f64]) -> (Vec<f64>, Vec<[f64; DIM]>) {
        let xn = nat(x);
        let (nu, _, delta, _, _) = xn;
        let mm = self.moments(x);
        let w = self.target / mm.mean1;
        let ln_w = w.ln();
        let dn = [ln_w + mm.e_d[0], mm.e_d[1], mm.e_d[2], mm.e_d[3], mm.e_d[4]];
        let jac = [nu + 1.0, 1.0, delta - 1.0, 1.0, 1.0];
        let constant = (nu + 1.0) * ln_w + mm.ln_norm1;
        (0..self.len())
            .into_par_iter()
            .map(|i| {
                let t = self.sample(i, &xn, w);
                let d_w = t.d_w + (nu + 1.0) / w;
                let mut g = [0.0; DIM];
                for k in 0..DIM {
                    g[k] = (t.ds[k] + dn[k] - d_w * w * mm.dln_mean[k]) * jac[k];
                }
                (-nu * self.f[i].ln() + t.p + constant, g)
            })
            .unzip()
    }
}

impl Objective for JointObjective {
    /// Mean negative log-likelihood per contact and its gradient.
    fn eval(&self, x: &[f64], grad: &mut [f64]) -> f64 {
        let xn = nat(x);
        let (nu, _, delta, _, _) = xn;
        let mm = self.moments(x);
        let w = self.target / mm.mean1;
        let n = self.len() as f64;
        let chunk_sums = |c: usize| {
            let (mut sp, mut ds, mut d_w) = (0.0, [0.0; DIM], 0.0);
            for i in c * CHUNK..self.len().min((c + 1) * CHUNK) {
                let t = self.sample(i, &xn, w);
                sp += t.p;
                for k in 1..DIM {
                    ds[k] += t.ds[k];
                }
                d_w += t.d_w;
            }
            (sp, ds, d_w)
        };
        let (sp, mut ds, d_w) = (0..self.len().div_ceil(CHUNK))
            .into_par_iter()
            .map(chunk_sums)
            .collect::<Vec<_>>()
            .into_iter()
            .reduce(|(sp, mut ds, d_w), (sp2, ds2, d_w2)| {
                for k in 1..DIM {
                    ds[k] += ds2[k];
                }
                (sp + sp2, ds, d_w + d_w2)
            })
            .unwrap_or((0.0, [0.0; DIM], 0.0));
        ds[0] = -self.mean_ln_f;
        for v in &mut ds[1..] {
            *v /= n;
        }
        let ln_w = w.ln();
        let cost = -nu * self.mean_ln_f + sp / n + (nu + 1.0) * ln_w + mm.ln_norm1;
        let dn = [ln_w + mm.e_d[0], mm.e_d[1], mm.e_d[2], mm.e_d[3], mm.e_d[4]];
        let d_w = d_w / n + (nu + 1.0) / w;
        let jac = [nu + 1.0, 1.0, delta - 1.0, 1.0, 1.0];
        for k in 0..DIM {
            let dw_dk = -w * mm.dln_mean[k];
            grad[k] = (ds[k] + dn[k] + d_w * dw_dk) * jac[k];
        }
        cost
    }
}

/// An objective with some internal coordinates held fixed: it sees only
/// the free ones (`free`, in order) and fills the rest from `base`.
pub(crate) struct Restricted<'a, O: Objective> {
    pub(crate) inner: &'a O,
    pub(crate) free: Vec<usize>,
    pub(crate) base: Vec<f64>,
}

impl<O: Objective> Restricted<'_, O> {
    /// The full coordinates of free coordinates `y`.
    pub(crate) fn expand(&self, y: &[f64]) -> Vec<f64> {
        let mut x = self.base.clone();
        for (&k, &v) in self.free.iter().zip(y) {
            x[k] = v;
        }
        x
    }

    /// The free coordinates of full coordinates `x`.
    pub(crate) fn restrict(&self, x: &[f64]) -> Vec<f64> {
        self.free.iter().map(|&k| x[k]).collect()
    }
}

impl<O: Objective> Objective for Restricted<'_, O> {
    fn eval(&self, y: &[f64], grad: &mut [f64]) -> f64 {
        let x = self.expand(y);
        let mut g = vec![0.0; x.len()];
        let c = self.inner.eval(&x, &mut g);
        for (out, &k) in grad.iter_mut().zip(&self.free) {
            *out = g[k];
        }
        c
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Joint parameters near the paper's saturated state.
    pub(crate) const TRUTH: JointParams = JointParams {
        nu: 0.3,
        b: 0.8,
        w: 0.35,
        delta: 1.8,
        a_b: 0.4,
        theta_b: 0.3,
    };

    fn objective(n: usize) -> JointObjective {
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(2);
        let (f, a) = crate::synthetic::sample_joint(&TRUTH, n, &mut rng).unwrap();
        JointObjective::new(f, &a, 1.0)
    }

    /// Above [`CHUNK`] contacts the sums run in parallel chunks: the same
    /// bits on any number of threads, and the mean of the per-contact
    /// `ℓ_i` (each computed alone) to rounding.
    #[test]
    fn chunked_sums_do_not_depend_on_the_threads() {
        let obj = objective(2 * CHUNK + 1234);
        let x = vec![0.2, 2.0, -0.3, 0.2, 0.1];
        let on = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut g = vec![0.0; DIM];
            let c = pool.install(|| obj.eval(&x, &mut g));
            (
                c.to_bits(),
                g.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            )
        };
        let one = on(1);
        assert_eq!(one, on(2));
        assert_eq!(one, on(3));
        let (l, s) = obj.per_contact(&x);
        let mean_l = l.iter().sum::<f64>() / l.len() as f64;
        let cost = f64::from_bits(one.0);
        assert!(
            (mean_l - cost).abs() < 1e-12 * cost.abs(),
            "{mean_l} vs {cost}"
        );
        for k in 0..DIM {
            let mean = s.iter().map(|v| v[k]).sum::<f64>() / s.len() as f64;
            let g = f64::from_bits(one.1[k]);
            assert!(
                (mean - g).abs() < 1e-10 * (1.0 + g.abs()),
                "{k}: {mean} vs {g}"
            );
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let obj = objective(800);
        let x = vec![0.2, 2.0, -0.3, 0.2, 0.1];
        let mut g = vec![0.0; DIM];
        obj.eval(&x, &mut g);
        let mut tmp = vec![0.0; DIM];
        for k in 0..DIM {
            let h = 1e-6;
            let mut xp = x.clone();
            let mut xm = x.clone();
            xp[k] += h;
            xm[k] -= h;
            let fd = (obj.eval(&xp, &mut tmp) - obj.eval(&xm, &mut tmp)) / (2.0 * h);
            assert!(
                (fd - g[k]).abs() < 1e-6 * (1.0 + g[k].abs()),
                "param {k}: {fd} vs {}",
                g[k]
            );
        }
        // The constraint holds: the model mean at the derived w is the target.
        assert!((obj.params(&x).mean() - 1.0).abs() < 1e-9);
    }

    /// The scores average to the gradient, and one contact's score is the
    /// derivative of its own ℓ_i (the objective of that contact alone, with
    /// the normalisation and w of the whole set).
    #[test]
    fn scores_average_to_the_gradient() {
        let obj = objective(500);
        let x = vec![0.25, 2.1, -0.2, 0.15, -0.05];
        let mut g = vec![0.0; DIM];
        obj.eval(&x, &mut g);
        let s = obj.scores(&x);
        for k in 0..DIM {
            let mean = s.iter().map(|v| v[k]).sum::<f64>() / s.len() as f64;
            assert!((mean - g[k]).abs() < 1e-12 * (1.0 + g[k].abs()), "{k}");
        }
        // ℓ_i = n·cost(all) − (n−1)·cost(all but i) holds because w and N
        // depend on x only: check contact 7 by finite differences.
        let i = 7;
        let mut rest = obj.f.clone();
        rest.remove(i);
        let alpha: Vec<f64> = (0..obj.len())
            .filter(|&j| j != i)
            .map(|j| 0.5 * obj.sin2[j].atan2(obj.cos2[j]))
            .collect();
        let others = JointObjective::new(rest, &alpha, 1.0);
        let n = obj.len() as f64;
        let li = |x: &[f64]| {
            let mut t = vec![0.0; DIM];
            n * obj.eval(x, &mut t) - (n - 1.0) * others.eval(x, &mut t)
        };
        for k in 0..DIM {
            let h = 1e-6;
            let mut xp = x.clone();
            let mut xm = x.clone();
            xp[k] += h;
            xm[k] -= h;
            let fd = (li(&xp) - li(&xm)) / (2.0 * h);
            assert!(
                (fd - s[i][k]).abs() < 1e-5 * (1.0 + fd.abs()),
                "{k}: {fd} vs {}",
                s[i][k]
            );
        }
    }
}
