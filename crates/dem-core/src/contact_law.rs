//! The linear spring–dashpot contact law with Coulomb friction and a scalar
//! tangential spring.
//!
//! For a contact between i and j with r_ij = r_i − r_j (minimum image),
//! d = |r_ij|, n = r_ij/d, t = ẑ × n and overlap δ = R_i + R_j − d > 0:
//!
//! - lever arms ρ_i = R_i − δ/2, ρ_j = R_j − δ/2 (contact point at the centre
//!   of the overlap, so ρ_i + ρ_j = d);
//! - relative velocities v_n = v_ij·n, v_t = v_ij·t − (ρ_i ω_i + ρ_j ω_j);
//! - normal force f_n = k_n δ − γ_n m_eff v_n, m_eff = m_i m_j/(m_i + m_j);
//! - tangential trial force f_t = −k_t ξ − γ_t m_eff v_t, with ξ the signed
//!   spring elongation along t;
//! - Coulomb cap: if |f_t| > μ max(f_n, 0) the contact slides,
//!   f_t = μ max(f_n, 0) sign(f_t), and the spring is reset to
//!   ξ = −(f_t + γ_t m_eff v_t)/k_t;
//! - force on i: F_ij = f_n n + f_t t (on j: −F_ij); torques
//!   T_i = −ρ_i f_t and T_j = −ρ_j f_t (same sign, like meshing gears).
//!
//! The spring increment between two evaluations is the relative tangential
//! displacement of the contact points, Δξ = d Δφ − (ρ_i Δθ_i + ρ_j Δθ_j),
//! with Δφ the angle the branch vector turned (to first order
//! d Δφ = t_mid·Δr_ij); it contains any affine cell deformation automatically
//! and is exactly zero for rigid rotations and rolling (see
//! [`spring_increment`]).
//! In 2D the scalar ξ lives in the co-rotating contact frame, so the
//! rotate-and-rescale step of 3D codes is exact and implicit.

use serde::{Deserialize, Serialize};

use crate::CoreError;
use crate::math::{Real, Vector, perp};

/// Parameters of the contact law. Units: r̄ = 1, k_n = 1, density 1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContactParams {
    /// Normal stiffness k_n. Default 1.
    pub kn: Real,
    /// Tangential to normal stiffness ratio k_t/k_n. Default 0.5.
    pub kt_ratio: Real,
    /// Coulomb friction coefficient μ. Default 0.5.
    pub mu: Real,
    /// Normal damping rate γ_n (force −γ_n m_eff v_n). Default 0.5, as in the
    /// LAMMPS reference runs; relaxers switch dashpots off themselves.
    pub gamma_n: Real,
    /// Tangential damping rate γ_t (force −γ_t m_eff v_t). Default 0.25.
    pub gamma_t: Real,
}

impl Default for ContactParams {
    fn default() -> Self {
        ContactParams {
            kn: 1.0,
            kt_ratio: 0.5,
            mu: 0.5,
            gamma_n: 0.5,
            gamma_t: 0.25,
        }
    }
}

impl ContactParams {
    /// Tangential stiffness k_t = (k_t/k_n) k_n.
    #[inline]
    pub fn kt(&self) -> Real {
        self.kt_ratio * self.kn
    }

    /// The same law without dashpots (γ_n = γ_t = 0).
    pub fn without_damping(self) -> ContactParams {
        ContactParams {
            gamma_n: 0.0,
            gamma_t: 0.0,
            ..self
        }
    }

    /// Whether the law has no tangential force at all (μ = 0 or k_t = 0).
    #[inline]
    pub fn is_frictionless(&self) -> bool {
        self.mu == 0.0 || self.kt_ratio == 0.0
    }

    /// Checks that every parameter is finite and in its domain.
    pub fn validate(&self) -> Result<(), CoreError> {
        let check = |name: &'static str, value: Real, positive: bool| {
            let ok = value.is_finite() && if positive { value > 0.0 } else { value >= 0.0 };
            if ok {
                Ok(())
            } else {
                Err(CoreError::InvalidParameter {
                    name,
                    value,
                    reason: if positive {
                        "must be positive and finite"
                    } else {
                        "must be non-negative and finite"
                    },
                })
            }
        };
        check("kn", self.kn, true)?;
        check("kt_ratio", self.kt_ratio, false)?;
        check("mu", self.mu, false)?;
        check("gamma_n", self.gamma_n, false)?;
        check("gamma_t", self.gamma_t, false)
    }
}

/// Geometry of one touching pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactGeometry {
    /// Unit normal n = r_ij/d, from j to i.
    pub normal: Vector,
    /// Centre distance d.
    pub distance: Real,
    /// Overlap δ = R_i + R_j − d.
    pub overlap: Real,
    /// Lever arm ρ_i = R_i − δ/2.
    pub lever_i: Real,
    /// Lever arm ρ_j = R_j − δ/2.
    pub lever_j: Real,
}

impl ContactGeometry {
    /// Geometry of a pair with separation `r` (= r_i − r_j) and radii, or
    /// `None` when the disks do not overlap.
    #[inline]
    pub fn new(r: Vector, ri: Real, rj: Real) -> Option<ContactGeometry> {
        let sum = ri + rj;
        let d2 = r.length_squared();
        if d2 >= sum * sum {
            return None;
        }
        let distance = d2.sqrt();
        let overlap = sum - distance;
        Some(ContactGeometry {
            normal: r * (1.0 / distance),
            distance,
            overlap,
            lever_i: ri - 0.5 * overlap,
            lever_j: rj - 0.5 * overlap,
        })
    }

    /// Geometry from a separation whose length and inverse length are known.
    #[inline]
    pub fn from_distance(
        r: Vector,
        distance: Real,
        inv_distance: Real,
        ri: Real,
        rj: Real,
    ) -> Option<ContactGeometry> {
        let sum = ri + rj;
        if distance >= sum {
            return None;
        }
        let overlap = sum - distance;
        Some(ContactGeometry {
            normal: r * inv_distance,
            distance,
            overlap,
            lever_i: ri - 0.5 * overlap,
            lever_j: rj - 0.5 * overlap,
        })
    }

    /// The unit tangent t = ẑ × n.
    #[inline]
    pub fn tangent(&self) -> Vector {
        perp(self.normal)
    }
}

/// Forces of one contact.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ContactForce {
    /// Normal force f_n (positive = repulsive), dashpot included.
    pub fn_: Real,
    /// Signed tangential force f_t along t.
    pub ft: Real,
    /// Whether the Coulomb cap was hit (the contact slides).
    pub sliding: bool,
}

impl ContactForce {
    /// Force on i, F_ij = f_n n + f_t t.
    #[inline]
    pub fn vector(&self, g: &ContactGeometry) -> Vector {
        self.fn_ * g.normal + self.ft * g.tangent()
    }
}

/// Relative velocities (v_n, v_t) at the contact point.
#[inline]
pub fn contact_velocities(g: &ContactGeometry, vij: Vector, wi: Real, wj: Real) -> (Real, Real) {
    let vn = vij.dot(g.normal);
    let vt = vij.dot(g.tangent()) - (g.lever_i * wi + g.lever_j * wj);
    (vn, vt)
}

/// The tangential spring increment since the last evaluation, at which the
/// unit normal was `n_prev`, with rotations Δθ_i, Δθ_j since then:
///
/// Δξ = d Δφ − (ρ_i Δθ_i + ρ_j Δθ_j),
///
/// where Δφ is the angle the normal turned through and d = ρ_i + ρ_j the
/// current distance. To first order d Δφ = t_mid·Δr_ij (the relative
/// tangential displacement of the contact points); measuring it along the arc
/// makes the increment exactly zero for a rigid rotation of the pair and for
/// rolling without slip, where the chord t_mid·Δr_ij would leave an O(Δφ³)
/// error per step.
///
/// ```
/// use dem_core::{ContactGeometry, Vector, spring_increment};
/// // The normal turned by 0.01 rad; disk i rolled by the matching angle.
/// let g = ContactGeometry::new(1.9 * Vector::from_angle(0.01), 1.0, 1.0).unwrap();
/// let xi = spring_increment(&g, Vector::X, 0.0, 0.0);
/// assert!((xi - 1.9 * 0.01).abs() < 1e-15);
/// assert!(spring_increment(&g, Vector::X, 1.9 * 0.01 / g.lever_i, 0.0).abs() < 1e-15);
/// ```
#[inline]
pub fn spring_increment(g: &ContactGeometry, n_prev: Vector, dthi: Real, dthj: Real) -> Real {
    g.distance * turn_angle(n_prev, g.normal) - (g.lever_i * dthi + g.lever_j * dthj)
}

/// Signed angle between unit vectors `a` and `b`, with a short arcsine
/// series for the small turns of consecutive evaluations (no division).
#[inline]
fn turn_angle(a: Vector, b: Vector) -> Real {
    let (s, c) = (a.perp_dot(b), a.dot(b));
    if c > 0.0 && s.abs() < 1e-2 {
        // asin s = s + s³/6 + 3s⁵/40 + 5s⁷/112; the next term is below 1e-17·s.
        let s2 = s * s;
        s * (1.0 + s2 * (1.0 / 6.0 + s2 * (3.0 / 40.0 + s2 * (5.0 / 112.0))))
    } else {
        s.atan2(c)
    }
}

/// Evaluates the force law for a touching pair with spring `xi` (updated in
/// place by the Coulomb cap), relative velocities (v_n, v_t) and effective
/// mass m_eff.
///
/// ```
/// use dem_core::{ContactGeometry, ContactParams, Vector, contact_force};
/// let p = ContactParams::default().without_damping();
/// let g = ContactGeometry::new(Vector::new(1.9, 0.0), 1.0, 1.0).unwrap();
/// let mut xi = 0.01;
/// let f = contact_force(&p, &g, 0.0, 0.0, 1.0, &mut xi);
/// assert!((f.fn_ - 0.1).abs() < 1e-12); // k_n δ
/// assert!((f.ft + 0.005).abs() < 1e-12); // −k_t ξ, below μ f_n = 0.05
/// assert!(!f.sliding);
/// ```
#[inline]
pub fn contact_force(
    p: &ContactParams,
    g: &ContactGeometry,
    vn: Real,
    vt: Real,
    meff: Real,
    xi: &mut Real,
) -> ContactForce {
    let fn_ = p.kn * g.overlap - p.gamma_n * meff * vn;
    if p.is_frictionless() {
        *xi = 0.0;
        return ContactForce {
            fn_,
            ft: 0.0,
            sliding: false,
        };
    }
    let kt = p.kt();
    let damp_t = p.gamma_t * meff * vt;
    let trial = -kt * *xi - damp_t;
    let cap = p.mu * fn_.max(0.0);
    if trial.abs() <= cap {
        ContactForce {
            fn_,
            ft: trial,
            sliding: false,
        }
    } else {
        let ft = cap.copysign(trial);
        *xi = -(ft + damp_t) / kt;
        ContactForce {
            fn_,
            ft,
            sliding: true,
        }
    }
}

/// Effective mass m_i m_j/(m_i + m_j).
#[inline]
pub fn effective_mass(mi: Real, mj: Real) -> Real {
    mi * mj / (mi + mj)
}
