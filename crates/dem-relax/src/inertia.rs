//! The inertia FIRE's fictitious dynamics integrates with.
//!
//! Only the static state matters in a quasi-static step, so the masses of
//! FIRE's dynamics are free; they set how fast it gets there. With the
//! disks' own masses m = πr² the small disks with many contacts are the
//! stiffest oscillators and bound Δt, while the soft collective modes set the
//! number of steps. Scaling every disk's inertia with its own contact
//! stiffness (Jacobi preconditioning of the stiffness matrix K),
//!
//! m̃_i = k̄ max(z_i, 1),  Ĩ_i = k_θ R_i² max(z_i, 1),
//!
//! with z_i the disk's contacts, k̄ = (k_n + k_t)/2 the mean of a contact's
//! two spring constants (half the trace of its 2×2 block k_n n nᵀ + k_t t tᵀ)
//! and k_θ = k_t the rotational spring of a contact (k_n without tangential
//! springs, where no torque acts), the tangent stiffnesses of a typical
//! contact for a law that stiffens with the overlap
//! (`System::contact_stiffnesses`), gives every disk the same local frequency
//! scale, √(tr K_ii / 2m̃_i) = 1 for its translations and √(K_θθ/Ĩ_i) = 1
//! for its rotation, so one dimensionless Δt suits them all. Rattlers count
//! as one contact. The stiffnesses are taken when FIRE starts and again
//! when the number of contacts has changed, at most every
//! [`MASS_REFRESH_INTERVAL`] iterations, so a disk that gains contacts does
//! not stay too light for its springs.
//!
//! It takes fewer iterations than the disks' own masses over whole
//! compression and shear protocols (docs/performance.md, "FIRE: what was
//! measured", has the figures).

use dem_core::{Real, System};
use serde::{Deserialize, Serialize};

/// Fewest FIRE iterations between two takings of the stiffness-scaled
/// masses (a pass over the neighbour list; the contact count flickers).
/// They are retaken when the total number of contacts has changed, so a
/// contact gained while another is lost waits for the next change.
///
/// A disk whose contacts grow from z to z′ before its masses are retaken
/// oscillates at up to ω² = 2 max(k_n, k_t + k̄)/k̄ · z′/z: the normal mode
/// gives k_n/k̄ per contact, the tangential translation coupled with the
/// rotation (k_t/m̃ + k_t R²/Ĩ) gives (k_t + k̄)/k̄, and neighbours in
/// antiphase double it. Semi-implicit Euler is stable for Δt ω < 2, so with
/// the default law (k_t = k_n/2) and Δt = 0.65 a disk tolerates
/// z′/z < 2.8; beyond that it oscillates until its masses are retaken
/// (FIRE's restarts and step limit bound the damage), which costs
/// iterations, not correctness.
pub const MASS_REFRESH_INTERVAL: usize = 10;

/// Which inertia FIRE integrates with, and the Δt_max rule that goes with it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum FireInertia {
    /// The disks' own mass m and moment of inertia I = m r²/2, with
    /// Δt_max = c √(m_min/k_max), k_max = max(k_n, 2 k_t): the scale of a
    /// disk on one contact (normal mode k_n/m, rotation on a tangential
    /// spring 2 k_t/m; coupled with the tangential translation that mode
    /// has ω² = 3 k_t/m, which c absorbs). FIRE becomes unstable above
    /// c ≈ 0.5.
    Physical {
        /// c in Δt_max = c √(m_min/k_max); 0.35 measured best.
        dt_max_factor: Real,
    },
    /// The stiffness-scaled inertia of the module docs, with
    /// Δt_max = c/ω_loc, where ω_loc = √(k̄ z_i/m̃_i) = 1 is the local
    /// frequency every disk has by construction (the masses carry the
    /// stiffness, so Δt_max is a pure number). The fastest real mode is
    /// faster, ω² ≤ 2 max(k_n, k_t + k̄)/k̄ (≈ 1.8² for k_t = k_n/2, see
    /// [`MASS_REFRESH_INTERVAL`]), and FIRE restarts hundreds of times per
    /// step above c ≈ 0.8.
    Stiffness {
        /// c in Δt_max = c/ω_loc; 0.65 measured best.
        dt_max_factor: Real,
    },
}

impl FireInertia {
    /// The disks' own inertia with its measured Δt_max factor 0.35.
    pub const PHYSICAL: FireInertia = FireInertia::Physical {
        dt_max_factor: 0.35,
    };

    /// The stiffness-scaled inertia with its measured Δt_max factor 0.65.
    pub const STIFFNESS: FireInertia = FireInertia::Stiffness {
        dt_max_factor: 0.65,
    };

    /// The factor c of either Δt_max rule.
    pub fn dt_max_factor(&self) -> Real {
        match *self {
            FireInertia::Physical { dt_max_factor } | FireInertia::Stiffness { dt_max_factor } => {
                dt_max_factor
            }
        }
    }

    /// Δt_max for the disks and contact law of `sys`.
    pub fn dt_max(&self, sys: &System) -> Real {
        match *self {
            FireInertia::Physical { dt_max_factor } => {
                let m_min = sys
                    .particles()
                    .mass()
                    .iter()
                    .copied()
                    .fold(Real::INFINITY, Real::min);
                let (kn, kt) = sys.contact_stiffnesses();
                let k_max = kn.max(2.0 * kt);
                if m_min.is_finite() {
                    dt_max_factor * (m_min / k_max).sqrt()
                } else {
                    dt_max_factor
                }
            }
            FireInertia::Stiffness { dt_max_factor } => dt_max_factor,
        }
    }

    /// The per-disk masses and moments of inertia FIRE integrates `sys`
    /// with, for the contacts of its last force evaluation.
    pub fn masses(&self, sys: &System) -> (Vec<Real>, Vec<Real>) {
        match self {
            FireInertia::Physical { .. } => {
                let q = sys.particles();
                (q.mass().to_vec(), q.inertia().to_vec())
            }
            FireInertia::Stiffness { .. } => stiffness_masses(sys),
        }
    }
}

/// m̃_i = k̄ max(z_i, 1) and Ĩ_i = k_θ R_i² max(z_i, 1) (module docs).
fn stiffness_masses(sys: &System) -> (Vec<Real>, Vec<Real>) {
    let z = sys.contacts_per_disk();
    let (kn, kt) = sys.contact_stiffnesses();
    let k_mean = 0.5 * (kn + kt);
    let k_rot = if kt > 0.0 { kt } else { kn };
    let radii = sys.particles().radii();
    z.iter()
        .zip(radii)
        .map(|(&z, &r)| {
            let z = Real::from(z.max(1));
            (k_mean * z, k_rot * r * r * z)
        })
        .unzip()
}
