//! Covariances of the joint fits.
//!
//! * **Hessian** (model-based): `C = H⁻¹`, `H` the Hessian of the total
//!   negative log-likelihood. Right when the model is true and the contacts
//!   are independent; neither holds for a packing.
//! * **Sandwich** (robust): `C = H⁻¹ J H⁻¹` with
//!   `J = G/(G−1) Σ_g s_g s_gᵀ`, `s_g = Σ_{i∈g} ∂ℓ_i/∂x` the summed scores of
//!   cluster `g` (Liang–Zeger). With one contact per cluster it is the
//!   Huber–White covariance, right under misspecification; with spatial
//!   blocks as clusters it also counts the correlation of neighbouring
//!   contacts (force chains), which makes the effective number of
//!   independent contacts smaller than their count.
//!
//! Both are computed in the internal coordinates and mapped to
//! `(ν, b, w, δ, a_b, θ_b)` by the Jacobian of the parameters.

use super::objective::{DIM, JointObjective};
use crate::linalg::{invert, propagate};
use crate::optimize::{Objective, hessian};
use serde::{Deserialize, Serialize};

/// How the reported errors are computed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ErrorModel {
    /// Inverse Hessian of the likelihood (independent contacts, true model).
    Hessian,
    /// Cluster-robust sandwich `H⁻¹ J H⁻¹` over the clusters given with the
    /// contacts (spatial blocks), or over single contacts without them.
    #[default]
    Sandwich,
}

/// Total-NLL Hessian of `obj` (which returns a per-contact mean) at `x`,
/// for `n` contacts.
pub(crate) fn total_hessian<O: Objective>(obj: &O, x: &[f64], n: usize) -> Vec<Vec<f64>> {
    hessian(obj, x)
        .into_iter()
        .map(|r| r.into_iter().map(|v| v * n as f64).collect())
        .collect()
}

/// `J = G/(G−1) Σ_g s_g s_gᵀ` of per-contact scores already summed per
/// cluster (`sums[g]`, the first `d` coordinates of each); `None` with
/// fewer than two clusters.
pub(crate) fn meat<S: AsRef<[f64]>>(
    sums: impl IntoIterator<Item = S>,
    d: usize,
) -> Option<Vec<Vec<f64>>> {
    let mut j = vec![vec![0.0; d]; d];
    let mut g = 0usize;
    for s in sums {
        let s = s.as_ref();
        g += 1;
        for a in 0..d {
            if s[a] == 0.0 {
                continue;
            }
            for b in 0..d {
                j[a][b] += s[a] * s[b];
            }
        }
    }
    if g < 2 {
        return None;
    }
    let c = g as f64 / (g - 1) as f64;
    for r in &mut j {
        for v in r {
            *v *= c;
        }
    }
    Some(j)
}

/// Sums the per-contact scores (in `dim` global coordinates, `place`
/// giving each local coordinate's global index) per cluster: `clusters[i]`
/// is contact `i`'s cluster, or every contact its own cluster.
pub(crate) fn cluster_sums(
    scores: &[[f64; DIM]],
    clusters: Option<&[u32]>,
    place: &[usize; DIM],
    dim: usize,
    into: &mut std::collections::BTreeMap<u64, Vec<f64>>,
    offset: u64,
) {
    for (i, s) in scores.iter().enumerate() {
        let key = match clusters {
            Some(c) => u64::from(c[i]),
            None => offset + i as u64,
        };
        let v = into.entry(key).or_insert_with(|| vec![0.0; dim]);
        for k in 0..DIM {
            if place[k] < dim {
                v[place[k]] += s[k];
            }
        }
    }
}

/// `H⁻¹` or `H⁻¹ J H⁻¹`; NaN when `H` is singular.
pub(crate) fn combine(h: &[Vec<f64>], j: Option<&[Vec<f64>]>) -> Vec<Vec<f64>> {
    let n = h.len();
    let Some(hi) = invert(h) else {
        return vec![vec![f64::NAN; n]; n];
    };
    match j {
        // H⁻¹ J H⁻¹ = propagate(H⁻¹, J) since H⁻¹ is symmetric.
        Some(j) => propagate(&hi, j),
        None => hi,
    }
}

/// Covariance of `(ν, b, w, δ, a_b, θ_b)` from the covariance `cx` of the
/// internal coordinates at `x`: numerical Jacobian for ν, b, w, δ (w
/// depends on every coordinate through the constraint), analytic for
/// `a_b = |(c, s)|`, `θ_b = ½ atan2(s, c)`.
pub(crate) fn natural_covariance(
    obj: &JointObjective,
    x: &[f64],
    cx: &[Vec<f64>],
) -> Vec<Vec<f64>> {
    if cx.iter().flatten().any(|v| !v.is_finite()) {
        return vec![vec![f64::NAN; 6]; 6];
    }
    let to_vec = |x: &[f64]| {
        let p = obj.params(x);
        [p.nu, p.b, p.w, p.delta]
    };
    let mut jac = vec![vec![0.0; DIM]; 6];
    for k in 0..DIM {
        let step = 1e-6 * (1.0 + x[k].abs());
        let mut xp = x.to_vec();
        let mut xm = x.to_vec();
        xp[k] += step;
        xm[k] -= step;
        let (vp, vm) = (to_vec(&xp), to_vec(&xm));
        for r in 0..4 {
            jac[r][k] = (vp[r] - vm[r]) / (2.0 * step);
        }
    }
    let (c, s) = (x[3], x[4]);
    let r2 = (c * c + s * s).max(1e-300);
    let r = r2.sqrt();
    jac[4][3] = c / r;
    jac[4][4] = s / r;
    jac[5][3] = -0.5 * s / r2;
    jac[5][4] = 0.5 * c / r2;
    propagate(&jac, cx)
}

/// The correlation matrix of a covariance (NaN where a variance is not
/// positive).
pub fn correlation(cov: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let sd: Vec<f64> = (0..cov.len()).map(|i| cov[i][i].sqrt()).collect();
    cov.iter()
        .enumerate()
        .map(|(i, r)| {
            r.iter()
                .enumerate()
                .map(|(j, v)| {
                    if sd[i] > 0.0 && sd[j] > 0.0 {
                        v / (sd[i] * sd[j])
                    } else {
                        f64::NAN
                    }
                })
                .collect()
        })
        .collect()
}

/// The internal covariances `(chosen by model, Hessian)` of one fit whose
/// free coordinates are `free` (the others held fixed: zero rows and
/// columns), for `n` contacts: the Hessian is computed once and serves
/// both; `scores` are asked for only by the sandwich.
pub(crate) fn fit_covariances<O: Objective>(
    restricted: &O,
    y: &[f64],
    free: &[usize],
    n: usize,
    scores: impl FnOnce() -> Vec<[f64; DIM]>,
    clusters: Option<&[u32]>,
    model: ErrorModel,
) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let h = total_hessian(restricted, y, n);
    let embed = |c: Vec<Vec<f64>>| {
        let mut full = vec![vec![0.0; DIM]; DIM];
        for (a, &ka) in free.iter().enumerate() {
            for (b, &kb) in free.iter().enumerate() {
                full[ka][kb] = c[a][b];
            }
        }
        full
    };
    let hess = embed(combine(&h, None));
    let chosen = match model {
        ErrorModel::Hessian => hess.clone(),
        ErrorModel::Sandwich => {
            let mut place = [usize::MAX; DIM];
            for (a, &k) in free.iter().enumerate() {
                place[k] = a;
            }
            let scores = scores();
            let j = match clusters {
                Some(_) => {
                    let mut sums = std::collections::BTreeMap::new();
                    cluster_sums(&scores, clusters, &place, free.len(), &mut sums, 0);
                    meat(sums.into_values(), free.len())
                }
                // Every contact its own cluster: its score is the cluster's sum.
                None => meat(
                    scores.iter().map(|s| {
                        let mut placed = [0.0; DIM];
                        for k in 0..DIM {
                            if place[k] < DIM {
                                placed[place[k]] = s[k];
                            }
                        }
                        placed
                    }),
                    free.len(),
                ),
            };
            embed(combine(&h, j.as_deref()))
        }
    };
    (chosen, hess)
}
