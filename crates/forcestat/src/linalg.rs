//! Tiny dense linear algebra for the few-parameter fits (normal equations,
//! Hessian inverses). Matrices are at most 6×6, so plain Gauss–Jordan with
//! partial pivoting is accurate and faster than pulling in a library.

/// Inverse of a square matrix, or `None` if it is singular to working precision.
pub(crate) fn invert(a: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let n = a.len();
    let mut m: Vec<Vec<f64>> = a
        .iter()
        .enumerate()
        .map(|(i, row)| {
            let mut r = row.clone();
            r.extend((0..n).map(|j| if i == j { 1.0 } else { 0.0 }));
            r
        })
        .collect();
    let scale = a
        .iter()
        .flat_map(|r| r.iter())
        .fold(0.0f64, |s, v| s.max(v.abs()));
    if !(scale.is_finite() && scale > 0.0) {
        return None;
    }
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| m[i][c].abs().total_cmp(&m[j][c].abs()))?;
        if m[p][c].abs() <= 1e-14 * scale {
            return None;
        }
        m.swap(c, p);
        let d = m[c][c];
        for v in &mut m[c] {
            *v /= d;
        }
        for r in 0..n {
            if r != c {
                let f = m[r][c];
                if f != 0.0 {
                    for k in 0..2 * n {
                        m[r][k] -= f * m[c][k];
                    }
                }
            }
        }
    }
    Some(m.into_iter().map(|r| r[n..].to_vec()).collect())
}

/// `J C Jᵀ` for a covariance `C` and Jacobian `J`.
pub(crate) fn propagate(j: &[Vec<f64>], c: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let m = j.len();
    let n = c.len();
    let mut out = vec![vec![0.0; m]; m];
    for a in 0..m {
        for b in 0..m {
            let mut s = 0.0;
            for k in 0..n {
                for l in 0..n {
                    s += j[a][k] * c[k][l] * j[b][l];
                }
            }
            out[a][b] = s;
        }
    }
    out
}

/// Weighted linear least squares: minimises `Σ w_i (y_i − Σ_k X_ik β_k)²`.
/// Returns `(β, (Xᵀ W X)⁻¹)`.
pub(crate) fn weighted_lsq(
    x: &[Vec<f64>],
    y: &[f64],
    w: &[f64],
) -> Option<(Vec<f64>, Vec<Vec<f64>>)> {
    let p = x.first()?.len();
    let mut a = vec![vec![0.0; p]; p];
    let mut rhs = vec![0.0; p];
    for ((row, &yi), &wi) in x.iter().zip(y).zip(w) {
        for k in 0..p {
            rhs[k] += wi * row[k] * yi;
            for l in 0..p {
                a[k][l] += wi * row[k] * row[l];
            }
        }
    }
    let inv = invert(&a)?;
    let beta = inv
        .iter()
        .map(|r| r.iter().zip(&rhs).map(|(u, v)| u * v).sum())
        .collect();
    Some((beta, inv))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_times_matrix_is_identity() {
        let a = vec![
            vec![4.0, 1.0, 0.5],
            vec![1.0, 3.0, -0.2],
            vec![0.5, -0.2, 2.0],
        ];
        let inv = invert(&a).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let s: f64 = (0..3).map(|k| a[i][k] * inv[k][j]).sum();
                assert!((s - if i == j { 1.0 } else { 0.0 }).abs() < 1e-14);
            }
        }
        assert!(invert(&[vec![1.0, 2.0], vec![2.0, 4.0]]).is_none());
    }
}
