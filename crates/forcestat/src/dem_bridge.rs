//! The bridge from dem-core (feature `dem-core`): a state's contacts as a
//! [`ContactSet`], and its stress's invariants as [`StressInvariants`].
//!
//! The two crates use the same conventions, so the bridge copies numbers
//! and converts nothing: dem-core's [`ContactRecord`] has the branch vector
//! `l = r_i − r_j`, the normal `n = l/|l|` with `α = atan2(n_y, n_x)`
//! folded into `[0, π)`, `f_n = k_n δ`, and `f_t` signed along
//! `t = ẑ × n`, the force on i being `F = f_n n + f_t t` — forcestat's
//! convention (crate docs). Folding α swaps the roles of i and j, which
//! turns both `F` and `t` and leaves `f_t` as it is.

use dem_core::observables::{ContactRecord, Stress};

use crate::anisotropy::{StressInvariants, check_finite};
use crate::sample::ContactSet;
use crate::{ForcestatError, Result};

impl ContactSet {
    /// The contacts of a dem-core state (`System::contacts`), with their
    /// branch vectors: `F_n` = `fn_`, `f_t` = `ft`, `α` = `alpha`,
    /// `l` = `branch`.
    ///
    /// Errors as [`ContactSet::from_slices`] and
    /// [`ContactSet::with_branch_vectors`] (non-finite or negative forces,
    /// zero branch vectors, sums that overflow).
    ///
    /// ```
    /// use dem_box::Cell;
    /// use dem_core::{ContactParams, Particles, System, Vector};
    /// use forcestat::sample::ContactSet;
    /// let p = Particles::new(vec![Vector::new(5.0, 5.0), Vector::new(6.9, 5.0)], vec![1.0, 1.0])
    ///     .unwrap();
    /// let sys = System::new(Cell::square(20.0).unwrap(), p, ContactParams::default(), 0.3).unwrap();
    /// let set = ContactSet::from_records(&sys.contacts()).unwrap();
    /// assert_eq!(set.len(), 1);
    /// assert!((set.f_n()[0] - 0.1).abs() < 1e-12); // k_n δ with δ = 0.1
    /// let l = set.branch().unwrap()[0]; // r_i − r_j, i = 0
    /// assert!((l[0] + 1.9).abs() < 1e-12 && l[1] == 0.0);
    /// ```
    pub fn from_records(records: &[ContactRecord]) -> Result<ContactSet> {
        let f_n: Vec<f64> = records.iter().map(|c| c.fn_).collect();
        let f_t: Vec<f64> = records.iter().map(|c| c.ft).collect();
        let alpha: Vec<f64> = records.iter().map(|c| c.alpha).collect();
        let branch: Vec<[f64; 2]> = records.iter().map(|c| c.branch.to_array()).collect();
        ContactSet::from_slices(&f_n, &f_t, &alpha)?.with_branch_vectors(&branch)
    }
}

/// dem-core's stress invariants as forcestat's: the same
/// `p = pressure`, `τ = shear`, `σ₁, σ₂ = eigenvalues` (both types take
/// them of the symmetric part, compression positive), and
/// `θ_σ = major_axis` folded from dem-core's `(−π/2, π/2]` into
/// forcestat's `[0, π)` (a negative axis gains π). A tensor with a
/// non-finite component, or p ≤ 0, is an error, as for
/// [`crate::anisotropy::stress_invariants`].
///
/// ```
/// use dem_core::observables::Stress;
/// use forcestat::anisotropy::{StressInvariants, stress_invariants};
/// // Simple shear by a positive tilt: σ_xy < 0, the major axis at −45°.
/// let sigma = [[1.0, -0.5], [-0.5, 1.0]];
/// let s = Stress::from_tensor(sigma);
/// assert!((s.major_axis + std::f64::consts::FRAC_PI_4).abs() < 1e-15);
/// let inv = StressInvariants::try_from(&s).unwrap();
/// assert!((inv.theta_sigma - 3.0 * std::f64::consts::FRAC_PI_4).abs() < 1e-15);
/// assert_eq!((inv.p, inv.tau), (1.0, 0.5));
/// assert_eq!(inv, stress_invariants(sigma).unwrap());
/// assert!(StressInvariants::try_from(&Stress::from_tensor([[-1.0, 0.0], [0.0, -1.0]])).is_err());
/// ```
impl TryFrom<&Stress> for StressInvariants {
    type Error = ForcestatError;

    fn try_from(s: &Stress) -> Result<StressInvariants> {
        check_finite(&s.tensor)?;
        // σ₁,₂ = p ∓ τ, as dem-core's eigenvalues.
        StressInvariants::from_invariants(s.pressure, s.shear, s.major_axis)
    }
}
