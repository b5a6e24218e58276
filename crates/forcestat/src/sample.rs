//! Contact samples: normal force, signed tangential force, orientation and an
//! optional branch vector, validated once so every estimator can trust them:
//! every value finite, and every sum the estimators take (the mean forces,
//! the stress) finite too.

use crate::error::{ForcestatError, Result};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Folds an orientation into `[0, π)`.
///
/// A contact seen from the other particle has orientation `α + π`, so
/// statistics of unordered contacts live on `[0, π)`.
///
/// ```
/// use forcestat::sample::fold_angle;
/// assert!((fold_angle(-0.25) - (std::f64::consts::PI - 0.25)).abs() < 1e-15);
/// assert_eq!(fold_angle(0.5), 0.5);
/// ```
pub fn fold_angle(alpha: f64) -> f64 {
    let a = alpha.rem_euclid(PI);
    // rem_euclid can round up to exactly π for tiny negative inputs.
    if a >= PI { 0.0 } else { a }
}

/// One contact, as given by the user.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Contact {
    /// Normal force `F_n ≥ 0` (repulsion positive), any force unit.
    pub f_n: f64,
    /// Signed tangential force along `t = ẑ × n = (−sin α, cos α)`.
    pub f_t: f64,
    /// Orientation `α` of the contact normal `n = (cos α, sin α)`, radians;
    /// folded into `[0, π)` on construction of a [`ContactSet`].
    pub alpha: f64,
    /// Optional branch vector `l` (centre to centre), needed only for the
    /// stress tensor.
    pub branch: Option<[f64; 2]>,
}

/// A validated set of contacts of one state (structure of arrays).
///
/// Invariants: `f_n` finite and `≥ 0`, `f_t` finite, `alpha` finite and folded
/// into `[0, π)`, branch vectors (if any) finite and non-zero with a finite
/// length, and the sums Σ F_n, Σ |f_t| and Σ (|F_n| + |f_t|)|l| finite, so
/// that means, normalised forces and the stress never overflow (values of
/// 1e308 made the mean infinite, every normalised force 0 and the
/// anisotropies NaN; that is [`ForcestatError::Overflow`] now). A branch vector
/// need not be parallel to the normal n(α): in experiments (photoelastic
/// disks, non-spherical grains) the contact point is off the centre line.
#[derive(Clone, Debug, Serialize)]
pub struct ContactSet {
    f_n: Vec<f64>,
    f_t: Vec<f64>,
    alpha: Vec<f64>,
    branch: Option<Vec<[f64; 2]>>,
}

fn check_fn(index: usize, v: f64) -> Result<()> {
    if !v.is_finite() {
        return Err(ForcestatError::InvalidContact {
            index,
            field: "f_n",
            value: v,
            reason: "not finite",
        });
    }
    if v < 0.0 {
        return Err(ForcestatError::InvalidContact {
            index,
            field: "f_n",
            value: v,
            reason: "normal force must be >= 0",
        });
    }
    Ok(())
}

fn check_finite(index: usize, field: &'static str, v: f64) -> Result<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ForcestatError::InvalidContact {
            index,
            field,
            value: v,
            reason: "not finite",
        })
    }
}

/// Checks that the running sum of `values` stays finite,
/// naming the first contact at which it overflows.
fn check_sum(quantity: &'static str, values: impl Iterator<Item = f64>) -> Result<()> {
    let mut sum = 0.0;
    for (index, v) in values.enumerate() {
        sum += v;
        if !sum.is_finite() {
            return Err(ForcestatError::Overflow { quantity, index });
        }
    }
    Ok(())
}

/// The sums every estimator takes: Σ F_n and Σ |f_t| (the means the forces
/// are normalised by) must be finite.
fn check_force_sums(f_n: &[f64], f_t: &[f64]) -> Result<()> {
    check_sum("f_n", f_n.iter().copied())?;
    check_sum("|f_t|", f_t.iter().map(|x| x.abs()))
}

/// A branch vector must be finite with a finite, non-zero length.
fn check_branch(i: usize, l: [f64; 2]) -> Result<f64> {
    check_finite(i, "l_x", l[0])?;
    check_finite(i, "l_y", l[1])?;
    let norm = l[0].hypot(l[1]);
    if norm == 0.0 {
        return Err(ForcestatError::InvalidContact {
            index: i,
            field: "l_x",
            value: l[0],
            reason: "branch vector has zero length",
        });
    }
    if !norm.is_finite() {
        return Err(ForcestatError::InvalidContact {
            index: i,
            field: "l_x",
            value: l[0],
            reason: "branch vector length overflows",
        });
    }
    Ok(norm)
}

/// The stress σ = (1/A) Σ l ⊗ F is bounded by Σ (|F_n| + |f_t|) |l|, which
/// must be finite.
fn check_stress_sum(f_n: &[f64], f_t: &[f64], norms: &[f64]) -> Result<()> {
    check_sum(
        "F·l",
        f_n.iter()
            .zip(f_t)
            .zip(norms)
            .map(|((a, b), l)| (a.abs() + b.abs()) * l),
    )
}

fn check_len(field: &'static str, expected: usize, got: usize) -> Result<()> {
    if expected == got {
        Ok(())
    } else {
        Err(ForcestatError::LengthMismatch {
            field,
            expected,
            got,
        })
    }
}

impl ContactSet {
    /// Builds a set from parallel slices of `F_n`, signed `f_t` and `α`
    /// (radians, any range; folded into `[0, π)`).
    ///
    /// ```
    /// use forcestat::sample::ContactSet;
    /// let s = ContactSet::from_slices(&[1.0, 3.0], &[0.1, -0.2], &[0.0, 4.0]).unwrap();
    /// assert_eq!(s.len(), 2);
    /// assert!((s.alpha()[1] - (4.0 - std::f64::consts::PI)).abs() < 1e-15);
    /// assert!((s.mean_f_n() - 2.0).abs() < 1e-15);
    /// ```
    pub fn from_slices(f_n: &[f64], f_t: &[f64], alpha: &[f64]) -> Result<Self> {
        check_len("f_t", f_n.len(), f_t.len())?;
        check_len("alpha", f_n.len(), alpha.len())?;
        for i in 0..f_n.len() {
            check_fn(i, f_n[i])?;
            check_finite(i, "f_t", f_t[i])?;
            check_finite(i, "alpha", alpha[i])?;
        }
        check_force_sums(f_n, f_t)?;
        Ok(Self {
            f_n: f_n.to_vec(),
            f_t: f_t.to_vec(),
            alpha: alpha.iter().map(|&a| fold_angle(a)).collect(),
            branch: None,
        })
    }

    /// Attaches branch vectors l (one per contact, from the centre of j to
    /// that of i). Each must be finite and non-zero; it may point anywhere
    /// relative to `n(α)` (it enters the stress σ = (1/A) Σ_c l ⊗ F, never
    /// the orientation statistics).
    ///
    /// ```
    /// // A contact point off the centre line: l is not along n(α = 0).
    /// let s = forcestat::sample::ContactSet::from_slices(&[1.0], &[0.0], &[0.0])
    ///     .unwrap()
    ///     .with_branch_vectors(&[[1.9, 0.2]])
    ///     .unwrap();
    /// assert_eq!(s.branch().unwrap()[0], [1.9, 0.2]);
    /// ```
    pub fn with_branch_vectors(mut self, branch: &[[f64; 2]]) -> Result<Self> {
        check_len("branch", self.len(), branch.len())?;
        let mut norms = Vec::with_capacity(branch.len());
        for (i, l) in branch.iter().enumerate() {
            norms.push(check_branch(i, *l)?);
        }
        check_stress_sum(&self.f_n, &self.f_t, &norms)?;
        self.branch = Some(branch.to_vec());
        Ok(self)
    }

    /// Builds a set from force vectors `F` (on particle i from j) and branch
    /// vectors `l = r_i − r_j`: `n = l/|l|`, `α = atan2(n_y, n_x)`,
    /// `F_n = F·n`, `f_t = F·t` with `t = ẑ × n`.
    ///
    /// ```
    /// use forcestat::sample::ContactSet;
    /// // Branch along +y, force with normal part 2 and tangential part −1 (t = −x̂).
    /// let s = ContactSet::from_vectors(&[[1.0, 2.0]], &[[0.0, 2.0]]).unwrap();
    /// assert!((s.f_n()[0] - 2.0).abs() < 1e-15);
    /// assert!((s.f_t()[0] + 1.0).abs() < 1e-15);
    /// assert!((s.alpha()[0] - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    /// ```
    pub fn from_vectors(forces: &[[f64; 2]], branch: &[[f64; 2]]) -> Result<Self> {
        check_len("branch", forces.len(), branch.len())?;
        let mut f_n = Vec::with_capacity(forces.len());
        let mut f_t = Vec::with_capacity(forces.len());
        let mut alpha = Vec::with_capacity(forces.len());
        let mut norms = Vec::with_capacity(forces.len());
        for (i, (f, l)) in forces.iter().zip(branch).enumerate() {
            check_finite(i, "F_x", f[0])?;
            check_finite(i, "F_y", f[1])?;
            let d = check_branch(i, *l)?;
            let (nx, ny) = (l[0] / d, l[1] / d);
            let fnv = f[0] * nx + f[1] * ny;
            check_fn(i, fnv)?;
            let ftv = -f[0] * ny + f[1] * nx;
            check_finite(i, "f_t", ftv)?;
            f_n.push(fnv);
            f_t.push(ftv);
            alpha.push(fold_angle(ny.atan2(nx)));
            norms.push(d);
        }
        check_force_sums(&f_n, &f_t)?;
        check_stress_sum(&f_n, &f_t, &norms)?;
        Ok(Self {
            f_n,
            f_t,
            alpha,
            branch: Some(branch.to_vec()),
        })
    }

    /// Builds a set from [`Contact`] records. Branch vectors must be given
    /// for all contacts or for none.
    pub fn from_contacts(contacts: &[Contact]) -> Result<Self> {
        let f_n: Vec<f64> = contacts.iter().map(|c| c.f_n).collect();
        let f_t: Vec<f64> = contacts.iter().map(|c| c.f_t).collect();
        let alpha: Vec<f64> = contacts.iter().map(|c| c.alpha).collect();
        let set = Self::from_slices(&f_n, &f_t, &alpha)?;
        let with = contacts.iter().filter(|c| c.branch.is_some()).count();
        if with == 0 {
            return Ok(set);
        }
        if let Some(i) = contacts.iter().position(|c| c.branch.is_none()) {
            return Err(ForcestatError::InvalidContact {
                index: i,
                field: "branch",
                value: f64::NAN,
                reason: "branch vectors must be given for all contacts or none",
            });
        }
        let branch: Vec<[f64; 2]> = contacts.iter().filter_map(|c| c.branch).collect();
        set.with_branch_vectors(&branch)
    }

    /// Number of contacts.
    pub fn len(&self) -> usize {
        self.f_n.len()
    }

    /// True if there are no contacts.
    pub fn is_empty(&self) -> bool {
        self.f_n.is_empty()
    }

    /// Normal forces `F_n`.
    pub fn f_n(&self) -> &[f64] {
        &self.f_n
    }

    /// Signed tangential forces `f_t` along `t = ẑ × n`.
    pub fn f_t(&self) -> &[f64] {
        &self.f_t
    }

    /// Orientations folded into `[0, π)`.
    pub fn alpha(&self) -> &[f64] {
        &self.alpha
    }

    /// Branch vectors, if given.
    pub fn branch(&self) -> Option<&[[f64; 2]]> {
        self.branch.as_deref()
    }

    /// Contact `i` as a record (orientation folded).
    pub fn contact(&self, i: usize) -> Option<Contact> {
        (i < self.len()).then(|| Contact {
            f_n: self.f_n[i],
            f_t: self.f_t[i],
            alpha: self.alpha[i],
            branch: self.branch.as_ref().map(|b| b[i]),
        })
    }

    /// Mean normal force `⟨F_n⟩` (NaN for an empty set).
    pub fn mean_f_n(&self) -> f64 {
        mean(&self.f_n)
    }

    /// Mean absolute tangential force `⟨|f_t|⟩` (NaN for an empty set).
    pub fn mean_abs_f_t(&self) -> f64 {
        self.f_t.iter().map(|x| x.abs()).sum::<f64>() / self.len() as f64
    }

    /// Normalised normal forces `f_n = F_n/⟨F_n⟩` (mean over all contacts of the state).
    pub fn normalised_f_n(&self) -> Result<Vec<f64>> {
        let m = self.mean_f_n();
        if self.is_empty() || m <= 0.0 {
            return Err(ForcestatError::TooFewSamples {
                what: "normalised f_n (needs a positive mean)",
                needed: 1,
                got: self.f_n.iter().filter(|&&x| x > 0.0).count(),
            });
        }
        Ok(self.f_n.iter().map(|x| x / m).collect())
    }

    /// Normalised tangential magnitudes `f̃_t = |f_t|/⟨|f_t|⟩`.
    pub fn normalised_abs_f_t(&self) -> Result<Vec<f64>> {
        let m = self.mean_abs_f_t();
        if self.is_empty() || m <= 0.0 {
            return Err(ForcestatError::TooFewSamples {
                what: "normalised |f_t| (needs a positive mean)",
                needed: 1,
                got: self.f_t.iter().filter(|&&x| x != 0.0).count(),
            });
        }
        Ok(self.f_t.iter().map(|x| x.abs() / m).collect())
    }

    /// Stress tensor `σ_ab = (1/A) Σ_c F_a l_b`, compression positive, with
    /// `F = F_n n + f_t t` and `n = l/|l|` (so the `π` ambiguity of `α`
    /// cancels). Needs branch vectors.
    ///
    /// ```
    /// use forcestat::sample::ContactSet;
    /// let s = ContactSet::from_vectors(&[[2.0, 0.0]], &[[1.0, 0.0]]).unwrap();
    /// let sigma = s.stress_tensor(4.0).unwrap();
    /// assert_eq!(sigma, [[0.5, 0.0], [0.0, 0.0]]);
    /// ```
    pub fn stress_tensor(&self, area: f64) -> Result<[[f64; 2]; 2]> {
        if !(area.is_finite() && area > 0.0) {
            return Err(ForcestatError::InvalidParameter {
                name: "area",
                value: area,
                reason: "must be finite and > 0",
            });
        }
        let branch = self
            .branch
            .as_ref()
            .ok_or(ForcestatError::InvalidParameter {
                name: "branch",
                value: f64::NAN,
                reason: "the stress tensor needs branch vectors",
            })?;
        let mut s = [[0.0; 2]; 2];
        for (i, l) in branch.iter().enumerate() {
            let d = l[0].hypot(l[1]);
            let n = [l[0] / d, l[1] / d];
            let t = [-n[1], n[0]];
            let f = [
                self.f_n[i] * n[0] + self.f_t[i] * t[0],
                self.f_n[i] * n[1] + self.f_t[i] * t[1],
            ];
            for a in 0..2 {
                for b in 0..2 {
                    s[a][b] += f[a] * l[b];
                }
            }
        }
        for row in &mut s {
            for v in row {
                *v /= area;
            }
        }
        // The sums are finite (checked at construction); a tiny area can
        // still overflow the division.
        if s.iter().flatten().any(|v| !v.is_finite()) {
            return Err(ForcestatError::InvalidParameter {
                name: "area",
                value: area,
                reason: "so small that the stress overflows",
            });
        }
        Ok(s)
    }
}

pub(crate) fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_values_naming_index_and_field() {
        let e = ContactSet::from_slices(&[1.0, -1.0], &[0.0, 0.0], &[0.0, 0.0]).unwrap_err();
        assert!(matches!(
            e,
            ForcestatError::InvalidContact {
                index: 1,
                field: "f_n",
                ..
            }
        ));
        let e = ContactSet::from_slices(&[1.0], &[f64::NAN], &[0.0]).unwrap_err();
        assert!(matches!(
            e,
            ForcestatError::InvalidContact { field: "f_t", .. }
        ));
        let e = ContactSet::from_slices(&[1.0], &[0.0, 1.0], &[0.0]).unwrap_err();
        assert!(matches!(e, ForcestatError::LengthMismatch { .. }));
    }

    #[test]
    fn fold_is_in_range() {
        for &a in &[-1e-18, -PI, PI, 3.0 * PI + 0.1, -7.3, 1e6] {
            let f = fold_angle(a);
            assert!((0.0..PI).contains(&f), "{a} -> {f}");
        }
    }

    #[test]
    fn vectors_and_stress_are_consistent_under_pair_swap() {
        // Swapping i and j flips F and l: scalars and σ must not change.
        let f = [[0.3, 1.2], [-0.5, 0.1]];
        let l = [[0.2, 1.9], [-1.7, 0.4]];
        let a = ContactSet::from_vectors(&f, &l).unwrap();
        let fs: Vec<[f64; 2]> = f.iter().map(|v| [-v[0], -v[1]]).collect();
        let ls: Vec<[f64; 2]> = l.iter().map(|v| [-v[0], -v[1]]).collect();
        let b = ContactSet::from_vectors(&fs, &ls).unwrap();
        for i in 0..2 {
            assert!((a.f_n()[i] - b.f_n()[i]).abs() < 1e-15);
            assert!((a.f_t()[i] - b.f_t()[i]).abs() < 1e-15);
            assert!((a.alpha()[i] - b.alpha()[i]).abs() < 1e-15);
        }
        // Brute-force stress from the raw vectors.
        let sa = a.stress_tensor(2.0).unwrap();
        for p in 0..2 {
            for q in 0..2 {
                let direct: f64 = (0..2).map(|c| f[c][p] * l[c][q]).sum::<f64>() / 2.0;
                assert!((sa[p][q] - direct).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn branch_vectors_may_leave_the_centre_line_but_not_vanish() {
        let s = ContactSet::from_slices(&[1.0], &[0.0], &[0.3]).unwrap();
        assert!(
            s.clone()
                .with_branch_vectors(&[[0.3f64.cos(), 0.3f64.sin()]])
                .is_ok()
        );
        assert!(
            s.clone()
                .with_branch_vectors(&[[-0.3f64.cos(), -0.3f64.sin()]])
                .is_ok()
        );
        // Off the normal (a contact point off the centre line): accepted.
        assert!(s.clone().with_branch_vectors(&[[1.0, 0.0]]).is_ok());
        assert!(s.clone().with_branch_vectors(&[[0.0, 0.0]]).is_err());
        assert!(s.with_branch_vectors(&[[f64::NAN, 1.0]]).is_err());
    }
}
