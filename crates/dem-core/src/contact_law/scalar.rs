//! The contact law for one contact: the public scalar API, built from the
//! equations of `equations.rs` with [`Real`] as their [`Num`].

use serde::{Deserialize, Serialize};

use super::equations::{self, Num};
use super::params::{ContactLaw, ContactParams};
use crate::math::{Real, Vector, perp};

impl Num for Real {
    type Mask = bool;
    const ZERO: Real = 0.0;

    #[inline(always)]
    fn splat(x: Real) -> Real {
        x
    }

    #[inline(always)]
    fn abs(self) -> Real {
        Real::abs(self)
    }

    #[inline(always)]
    fn sqrt(self) -> Real {
        Real::sqrt(self)
    }

    #[inline(always)]
    fn max(self, other: Real) -> Real {
        Real::max(self, other)
    }

    #[inline(always)]
    fn copysign(self, sign: Real) -> Real {
        Real::copysign(self, sign)
    }

    #[inline(always)]
    fn less_than(self, other: Real) -> bool {
        self < other
    }

    #[inline(always)]
    fn greater_than(self, other: Real) -> bool {
        self > other
    }

    #[inline(always)]
    fn at_most(self, other: Real) -> bool {
        self <= other
    }

    #[inline(always)]
    fn select_or(mask: bool, if_true: Real, if_false: impl FnOnce() -> Real) -> Real {
        if mask { if_true } else { if_false() }
    }

    #[inline(always)]
    fn or_atan2(self, keep: bool, s: Real, c: Real) -> Real {
        if keep { self } else { s.atan2(c) }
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
    /// Reduced radius R* = R_i R_j/(R_i + R_j) (the Hertz–Mindlin law's
    /// contact radius is √(R* δ)).
    pub reduced_radius: Real,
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
        Some(ContactGeometry::of(r, distance, 1.0 / distance, ri, rj))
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
        if distance >= ri + rj {
            return None;
        }
        Some(ContactGeometry::of(r, distance, inv_distance, ri, rj))
    }

    /// The geometry of the equations, as the public type.
    #[inline]
    fn of(r: Vector, distance: Real, inv_distance: Real, ri: Real, rj: Real) -> ContactGeometry {
        ContactGeometry::from_equations(&equations::geometry(
            r.x,
            r.y,
            distance,
            inv_distance,
            ri,
            rj,
        ))
    }

    #[inline]
    fn from_equations(g: &equations::Geometry<Real>) -> ContactGeometry {
        ContactGeometry {
            normal: Vector::new(g.nx, g.ny),
            distance: g.distance,
            overlap: g.overlap,
            lever_i: g.lever_i,
            lever_j: g.lever_j,
            reduced_radius: g.reduced_radius,
        }
    }

    #[inline]
    fn to_equations(self) -> equations::Geometry<Real> {
        equations::Geometry {
            nx: self.normal.x,
            ny: self.normal.y,
            distance: self.distance,
            overlap: self.overlap,
            lever_i: self.lever_i,
            lever_j: self.lever_j,
            reduced_radius: self.reduced_radius,
        }
    }

    /// The law's stiffness factor s for this contact
    /// ([`ContactParams::stiffness_factor`]): 1, or the contact radius
    /// a = √(R* δ) of the Hertz–Mindlin law.
    #[inline]
    pub fn stiffness_factor(&self, p: &ContactParams) -> Real {
        p.stiffness_factor(self.overlap, self.reduced_radius)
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
        let (x, y) = equations::force_on_i(self.fn_, self.ft, g.normal.x, g.normal.y);
        Vector::new(x, y)
    }
}

/// Relative velocities (v_n, v_t) at the contact point.
#[inline]
pub fn contact_velocities(g: &ContactGeometry, vij: Vector, wi: Real, wj: Real) -> (Real, Real) {
    equations::relative_velocities(&g.to_equations(), vij.x, vij.y, wi, wj)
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
/// error per step. Small turns take an arcsine series (no division), large
/// ones atan2.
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
    let angle = equations::turn_angle(n_prev.x, n_prev.y, g.normal.x, g.normal.y);
    equations::spring_increment(&g.to_equations(), angle, dthi, dthj)
}

/// Evaluates the force law `p` (either [`crate::ContactLaw`]) for a
/// touching pair with spring `xi` (updated in place by the Coulomb cap),
/// relative velocities (v_n, v_t) and effective mass m_eff:
///
/// f_n = k_n s δ − γ_n m_eff v_n,  f_t = −k_t s ξ − γ_t m_eff v_t,
/// |f_t| ≤ μ max(f_n, 0),
///
/// with the law's stiffness factor s (1, or √(R* δ) for Hertz–Mindlin).
/// Where the cap holds, ξ becomes −(f_t + γ_t m_eff v_t)/(k_t s).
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
/// // Hertz–Mindlin with k_n = 1, k_t/k_n = 1.5: a = √(R* δ) = √0.05.
/// let h = ContactParams::hertz_mindlin(1.5, 0.0, 0.5).unwrap();
/// let a = 0.05f64.sqrt();
/// let mut xi = 0.01;
/// let f = contact_force(&h, &g, 0.0, 0.0, 1.0, &mut xi);
/// assert!((f.fn_ - a * 0.1).abs() < 1e-15);
/// assert!((f.ft + 1.5 * a * 0.01).abs() < 1e-15);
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
    let k = stiffness_of(p, &g.to_equations());
    let fn_ = equations::normal_force(p, &k, g.overlap, vn, meff);
    if p.is_frictionless() {
        *xi = 0.0;
        return ContactForce {
            fn_,
            ft: 0.0,
            sliding: false,
        };
    }
    let (ft, stick) = equations::tangential_force(p, &k, fn_, vt, meff, xi);
    ContactForce {
        fn_,
        ft,
        sliding: !stick,
    }
}

/// The rolling resistance of law `p` on a contact of geometry `g` with
/// normal force f_n and rolling spring `xi_r` (updated in place by the cap;
/// see [`crate::RollingResistance`]): returns the rolling torque
/// M = R* f_r on i (−M on j), f_r = −k_r s ξ_r capped at μ_r max(f_n, 0).
/// Zero (and ξ_r unchanged) without rolling resistance.
///
/// ```
/// use dem_core::{ContactGeometry, ContactParams, RollingResistance, Vector, rolling_torque};
/// let p = ContactParams {
///     rolling: Some(RollingResistance { kr_ratio: 0.25, mu_r: 0.1 }),
///     ..ContactParams::default()
/// };
/// let g = ContactGeometry::new(Vector::new(1.9, 0.0), 1.0, 1.0).unwrap(); // R* = 1/2
/// let mut xi_r = 0.01;
/// assert!((rolling_torque(&p, &g, 0.1, &mut xi_r) + 0.5 * 0.25 * 0.01).abs() < 1e-17);
/// let mut far = 1.0; // capped at μ_r f_n = 0.01, the spring reset to 0.04
/// assert!((rolling_torque(&p, &g, 0.1, &mut far) + 0.5 * 0.01).abs() < 1e-17);
/// assert!((far - 0.04).abs() < 1e-16);
/// ```
pub fn rolling_torque(p: &ContactParams, g: &ContactGeometry, fn_: Real, xi_r: &mut Real) -> Real {
    if p.rolling.is_none() {
        return 0.0;
    }
    let geometry = g.to_equations();
    let k = stiffness_of(p, &geometry);
    equations::rolling_torque(p, &geometry, &k, fn_, xi_r)
}

/// The law's stiffnesses for one contact (the law chosen at run time).
fn stiffness_of(p: &ContactParams, g: &equations::Geometry<Real>) -> equations::Stiffness<Real> {
    match p.law {
        ContactLaw::Linear => equations::stiffness::<Real, false>(p, g),
        ContactLaw::HertzMindlin => equations::stiffness::<Real, true>(p, g),
    }
}

/// The rolling spring's increment R* (Δθ_i − Δθ_j) of a contact of
/// geometry `g` whose disks turned by Δθ_i and Δθ_j since the last
/// evaluation (zero for a rigid rotation of the pair).
#[inline]
pub fn rolling_increment(g: &ContactGeometry, dthi: Real, dthj: Real) -> Real {
    equations::rolling_increment(&g.to_equations(), dthi, dthj)
}

/// Effective mass m_i m_j/(m_i + m_j).
#[inline]
pub fn effective_mass(mi: Real, mj: Real) -> Real {
    mi * mj / (mi + mj)
}
