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
//! springs, where no torque acts), gives every disk the same local frequency
//! scale, √(tr K_ii / 2m̃_i) = 1 for its translations and √(K_θθ/Ĩ_i) = 1
//! for its rotation, so one dimensionless Δt suits them all. Rattlers count
//! as one contact. The stiffnesses are taken when FIRE starts and again
//! when the number of contacts has changed, at most every
//! [`MASS_REFRESH_INTERVAL`] iterations, so a disk that gains contacts does
//! not stay too light for its springs.
//!
//! Measured (docs/ARCHITECTURE.md, "FIRE: what was measured"): 10–27 %
//! fewer iterations than with the disks' own masses over whole compression
//! and shear protocols of 10 000 and 20 000 disks; 4–11 % fewer on the
//! relax bench's steps, whose slowest got 15 % shorter.

use dem_core::{Real, System};
use serde::{Deserialize, Serialize};

/// Fewest FIRE iterations between two takings of the stiffness-scaled
/// masses (a pass over the neighbour list; the contact count flickers). A
/// disk whose contacts grow from z to z′ meanwhile oscillates at up to
/// ω² = 2 (k_n/k̄) z′/z (neighbours in antiphase), so with Δt_max = 0.65
/// semi-implicit Euler (stable for Δt ω < 2) tolerates z′/z up to ≈ 3.5.
pub const MASS_REFRESH_INTERVAL: usize = 10;

/// Which inertia FIRE integrates with, and the Δt_max rule that goes with it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum FireInertia {
    /// The disks' own mass m and moment of inertia I = m r²/2, with
    /// Δt_max = c √(m_min/k_max), k_max = max(k_n, 2 k_t) (a disk on one
    /// contact; the rotational mode of a disk on a tangential spring has
    /// ω² = 2 k_t/m). FIRE becomes unstable above c ≈ 0.5.
    Physical {
        /// c in Δt_max = c √(m_min/k_max); 0.35 measured best.
        dt_max_factor: Real,
    },
    /// The stiffness-scaled inertia of the module docs, with
    /// Δt_max = c/ω_loc, where ω_loc = √(k̄ z_i/m̃_i) = 1 is the local
    /// frequency every disk has by construction (the masses carry the
    /// stiffness, so Δt_max is a pure number). FIRE restarts hundreds of
    /// times per step above c ≈ 0.8.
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
                let p = sys.params();
                let k_max = p.kn.max(2.0 * p.kt());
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
    let n = sys.particles().len();
    let mut z = vec![0u32; n];
    for s in sys.neighbors().pairs().iter().filter(|s| s.touching) {
        z[s.i as usize] += 1;
        z[s.j as usize] += 1;
    }
    let p = sys.params();
    let k_mean = 0.5 * (p.kn + p.kt());
    let k_rot = if p.kt() > 0.0 { p.kt() } else { p.kn };
    let radii = sys.particles().radii();
    z.iter()
        .zip(radii)
        .map(|(&z, &r)| {
            let z = Real::from(z.max(1));
            (k_mean * z, k_rot * r * r * z)
        })
        .unzip()
}
