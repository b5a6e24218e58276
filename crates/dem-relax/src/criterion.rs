//! The force-balance criterion and the residuals it measures.

use dem_core::reduce::fixed_order_sum_max;
use dem_core::{ForceTotals, Particles, Real, System};
use serde::{Deserialize, Serialize};

/// Why a relaxation stopped: which convergence criterion the state met,
/// or (inside an error) why it did not.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// Both relative residuals reached the tolerance: max|F|/⟨f_n⟩ ≤ tol
    /// and max(|T|/R)/⟨f_n⟩ ≤ tol.
    Converged,
    /// The relative residuals are above the tolerance, but every force and
    /// torque is below the absolute floor ([`effective_floor`]):
    /// the forces are at the rounding level of the overlaps, where a
    /// relative residual means nothing (an unjammed packing keeps contacts
    /// of overlap ~ε L whose forces no relaxer can remove).
    ForceFloor,
    /// The state has no contacts: relaxed by definition.
    NoContacts,
    /// The iteration budget ran out (only inside an error).
    IterationBudget,
    /// FIRE went uphill too many times in a row (only inside an error).
    Stuck,
}

/// The absolute force floor below which a state counts as relaxed:
/// max(`floor`, 32 ε k_n L_max), k_n the normal tangent stiffness of a
/// typical contact (`System::contact_stiffnesses`; k_n itself for the
/// linear law). Overlaps cannot be resolved below the rounding of the
/// coordinates, ε L_max (ε the f64 machine epsilon, L_max the longer cell
/// side), so an unjammed packing can keep a few contacts of overlap
/// ~ε L_max whose forces no relaxer can remove.
pub fn effective_floor(sys: &System, floor: Real) -> Real {
    let l = sys.cell().lx().max(sys.cell().ly());
    floor.max(32.0 * Real::EPSILON * sys.contact_stiffnesses().0 * l)
}

/// Residuals of a state relative to its mean normal force:
/// r_F = max_i |F_i| / ⟨f_n⟩ and r_T = max_i (|T_i|/R_i) / ⟨f_n⟩.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Residuals {
    /// max_i |F_i| / ⟨f_n⟩.
    pub force: Real,
    /// max_i |T_i|/R_i / ⟨f_n⟩.
    pub torque: Real,
    /// ⟨f_n⟩ over contacts.
    pub mean_normal_force: Real,
    /// Number of contacts.
    pub contacts: usize,
    /// max_i |F_i| in force units k_n r̄.
    pub max_force: Real,
    /// max_i |T_i|/R_i in force units.
    pub max_torque: Real,
}

impl Residuals {
    /// Residuals of the forces last evaluated on `sys`, with the totals that
    /// evaluation returned. Without contacts both residuals are 0: a state
    /// with no contacts is relaxed by definition.
    pub fn of(sys: &System, totals: &ForceTotals) -> Residuals {
        if totals.contacts == 0 {
            return Residuals::from_maxima(totals, 0.0, 0.0);
        }
        let p = sys.particles();
        let terms = maxima_terms(p);
        let ([], maxima) = fixed_order_sum_max(p.len(), |i| ([], terms(i)));
        Residuals::from_squared_maxima(totals, maxima)
    }

    /// [`Residuals::from_maxima`] from the maxima of [`maxima_terms`],
    /// [max_i |F_i|², max_i |T_i|/R_i]. √ is monotone and correctly rounded,
    /// so the root of the largest |F|² is the largest |F| bit for bit, at
    /// one root instead of N.
    pub(crate) fn from_squared_maxima(
        totals: &ForceTotals,
        [max_f2, max_t]: [Real; 2],
    ) -> Residuals {
        Residuals::from_maxima(totals, max_f2.sqrt(), max_t)
    }

    /// Residuals from max_i |F_i| and max_i |T_i|/R_i, for relaxers that
    /// compute these maxima in a pass of their own.
    ///
    /// ```
    /// use dem_core::ForceTotals;
    /// use dem_relax::Residuals;
    /// // 4 contacts carrying Σ f_n = 0.2, so ⟨f_n⟩ = 0.05.
    /// let totals = ForceTotals { contacts: 4, normal_force_sum: 0.2 };
    /// let r = Residuals::from_maxima(&totals, 1e-9, 5e-10);
    /// assert!((r.force - 2e-8).abs() < 1e-22 && (r.torque - 1e-8).abs() < 1e-22);
    /// assert!(!r.converged(1e-8, 1e-14) && r.converged(3e-8, 1e-14));
    /// ```
    pub fn from_maxima(totals: &ForceTotals, max_force: Real, max_torque: Real) -> Residuals {
        let mean = totals.mean_normal_force();
        if totals.contacts == 0 || mean <= 0.0 {
            return Residuals {
                force: 0.0,
                torque: 0.0,
                mean_normal_force: 0.0,
                contacts: totals.contacts,
                max_force: 0.0,
                max_torque: 0.0,
            };
        }
        Residuals {
            force: max_force / mean,
            torque: max_torque / mean,
            mean_normal_force: mean,
            contacts: totals.contacts,
            max_force,
            max_torque,
        }
    }

    /// Whether both residuals are at most `tol`, or every force and torque
    /// is below the absolute `floor` (a packing whose last overlaps are
    /// vanishing, far below any force scale of interest).
    pub fn converged(&self, tol: Real, floor: Real) -> bool {
        self.criterion(tol, floor).is_some()
    }

    /// Which criterion the state meets, if any: no contacts, both relative
    /// residuals at most `tol` ([`StopReason::Converged`]), or — only when
    /// the relative one fails — every force and torque below the absolute
    /// `floor` ([`StopReason::ForceFloor`]).
    ///
    /// ```
    /// use dem_core::ForceTotals;
    /// use dem_relax::{Residuals, StopReason};
    /// let totals = ForceTotals { contacts: 4, normal_force_sum: 4e-13 };
    /// // max|F| = 5e-14 is half of ⟨f_n⟩ = 1e-13, but below a floor of 1e-13.
    /// let r = Residuals::from_maxima(&totals, 5e-14, 0.0);
    /// assert_eq!(r.criterion(1e-8, 1e-13), Some(StopReason::ForceFloor));
    /// assert_eq!(r.criterion(1e-8, 1e-14), None);
    /// assert_eq!(r.criterion(0.6, 1e-14), Some(StopReason::Converged));
    /// ```
    pub fn criterion(&self, tol: Real, floor: Real) -> Option<StopReason> {
        if self.contacts == 0 {
            Some(StopReason::NoContacts)
        } else if self.force <= tol && self.torque <= tol {
            Some(StopReason::Converged)
        } else if self.max_force <= floor && self.max_torque <= floor {
            Some(StopReason::ForceFloor)
        } else {
            None
        }
    }
}

/// The per-disk terms whose maxima the residuals need: disk i gives
/// [|F_i|², |T_i|/R_i] (see [`Residuals::from_squared_maxima`]).
pub(crate) fn maxima_terms(p: &Particles) -> impl Fn(usize) -> [Real; 2] + Sync + Send + '_ {
    let (f, t, r) = (p.forces(), p.torques(), p.radii());
    move |i| [f[i].length_squared(), t[i].abs() / r[i]]
}
