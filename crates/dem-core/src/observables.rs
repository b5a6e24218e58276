//! Observables of one state: the contact list, the stress tensor and its
//! invariants, coordination, packing fraction and mean overlap.
//!
//! All quantities use the elastic forces at rest (v = ω = 0), i.e. the
//! forces of a relaxed state: f_n = k_n δ and f_t = −k_t ξ.

use glam::DMat2;
use serde::{Deserialize, Serialize};

use crate::contact_law::{ContactGeometry, contact_force, effective_mass, rolling_torque};
use crate::math::{Image, Real, Vector};
use crate::system::System;

/// Relative tolerance on the mobilisation |f_t|/(μ f_n) to count a contact
/// as sliding: the Coulomb cap leaves it at 1 up to rounding.
pub const SLIDING_TOLERANCE: Real = 1e-9;

/// One contact of a state, seen from i (i < j).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactRecord {
    /// First disk.
    pub i: u32,
    /// Second disk.
    pub j: u32,
    /// Image label k of j (r_ij = r_i − r_j − h k).
    pub image: Image,
    /// Branch vector l = r_ij, centre to centre.
    pub branch: Vector,
    /// Orientation α = atan2(n_y, n_x) folded into [0, π).
    pub alpha: Real,
    /// Overlap δ.
    pub overlap: Real,
    /// Normal force f_n = k_n δ.
    pub fn_: Real,
    /// Signed tangential force f_t along t = ẑ × n.
    pub ft: Real,
    /// Tangential spring ξ.
    pub xi: Real,
    /// Whether |f_t| = μ f_n (fully mobilised, sliding).
    pub sliding: bool,
    /// Rolling spring ξ_r (0 without rolling resistance).
    pub xi_roll: Real,
    /// Rolling torque M = R* f_r on i (−M on j; 0 without rolling
    /// resistance).
    pub rolling_torque: Real,
}

impl ContactRecord {
    /// Unit normal n = l/|l|.
    pub fn normal(&self) -> Vector {
        self.branch.normalize()
    }

    /// Force on i, f_n n + f_t t.
    pub fn force(&self) -> Vector {
        let n = self.normal();
        self.fn_ * n + self.ft * crate::math::perp(n)
    }
}

/// Folds an angle into [0, π).
pub fn fold_angle(alpha: Real) -> Real {
    let a = alpha.rem_euclid(std::f64::consts::PI);
    if a >= std::f64::consts::PI { 0.0 } else { a }
}

/// Stress tensor and its invariants, σ_ab = (1/A) Σ_c F_a l_b (F the
/// force on i, l = r_i − r_j the branch vector: compression positive).
///
/// Layout: `tensor[a][b]` = σ_ab with a, b ∈ {x = 0, y = 1}, row by row;
/// the invariants are those of the symmetric part, with σ_xy taken as
/// (σ_xy + σ_yx)/2:
///
/// p = (σ_xx + σ_yy)/2,  τ = √(((σ_xx − σ_yy)/2)² + σ_xy²),
/// σ₁,₂ = p ∓ τ,  θ = ½ atan2(2σ_xy, σ_xx − σ_yy) ∈ (−π/2, π/2].
///
/// forcestat's `StressInvariants` holds the same p, τ, σ₁ and σ₂ with the
/// axis folded into [0, π) (θ_σ = θ mod π); with its feature `dem-core` it
/// converts from this type (`StressInvariants::try_from(&stress)`).
/// Under simple shear by positive steps σ_xy < 0 (dem-box's
/// `Cell::simple_shear`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stress {
    /// The tensor as computed (may carry a tiny antisymmetric part), as
    /// [[σ_xx, σ_xy], [σ_yx, σ_yy]].
    pub tensor: [[Real; 2]; 2],
    /// Eigenvalues σ₁ ≤ σ₂ of the symmetric part.
    pub eigenvalues: [Real; 2],
    /// Pressure p = (σ₁ + σ₂)/2.
    pub pressure: Real,
    /// Shear stress τ = (σ₂ − σ₁)/2.
    pub shear: Real,
    /// Direction of the major principal stress σ₂,
    /// θ = ½ atan2(2σ_xy, σ_xx − σ_yy), in radians in (−π/2, π/2].
    pub major_axis: Real,
    /// Antisymmetric part (σ_xy − σ_yx)/2, zero in torque balance.
    pub antisymmetric: Real,
}

impl Stress {
    /// Invariants of a tensor [[σ_xx, σ_xy], [σ_yx, σ_yy]].
    ///
    /// ```
    /// use dem_core::observables::Stress;
    /// let s = Stress::from_tensor([[3.0, 1.0], [1.0, 3.0]]);
    /// assert!((s.pressure - 3.0).abs() < 1e-15);
    /// assert!((s.shear - 1.0).abs() < 1e-15);
    /// assert!((s.major_axis - std::f64::consts::FRAC_PI_4).abs() < 1e-15);
    /// ```
    pub fn from_tensor(t: [[Real; 2]; 2]) -> Stress {
        let sxy = 0.5 * (t[0][1] + t[1][0]);
        let p = 0.5 * (t[0][0] + t[1][1]);
        let half_diff = 0.5 * (t[0][0] - t[1][1]);
        let tau = half_diff.hypot(sxy);
        Stress {
            tensor: t,
            eigenvalues: [p - tau, p + tau],
            pressure: p,
            shear: tau,
            major_axis: 0.5 * (2.0 * sxy).atan2(t[0][0] - t[1][1]),
            antisymmetric: 0.5 * (t[0][1] - t[1][0]),
        }
    }

    /// Stress ratio τ/p.
    pub fn ratio(&self) -> Real {
        self.shear / self.pressure
    }
}

/// Coordination of a state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Coordination {
    /// Number of contacts N_c.
    pub contacts: usize,
    /// Z = 2 N_c / N over all disks.
    pub z: Real,
    /// Number of rattlers: disks left with fewer than `min_contacts`
    /// contacts after removing rattlers iteratively.
    pub rattlers: usize,
    /// Z over the non-rattlers, 2 N_c′ / (N − N_r).
    pub z_without_rattlers: Real,
    /// The rattler threshold used.
    pub min_contacts: usize,
}

/// Summary of one state.
///
/// The means count every touching pair, however small its overlap. A state
/// that has unjammed (its pressure collapsed by decades after a relaxation,
/// the network no longer rigid) keeps overlaps at the rounding level of the
/// positions, so ⟨δ⟩, Z and the force statistics of such a state look
/// plausible while they mean nothing: test [`StateSummary::is_jammed`]
/// before using them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StateSummary {
    /// Stress and invariants.
    pub stress: Stress,
    /// Coordination (rattlers: fewer than 2 contacts).
    pub coordination: Coordination,
    /// Packing fraction φ = Σ π R²/A.
    pub packing_fraction: Real,
    /// Mean overlap ⟨δ⟩ over contacts (0 without contacts).
    pub mean_overlap: Real,
    /// Mean normal force ⟨f_n⟩ over contacts (0 without contacts).
    pub mean_normal_force: Real,
    /// Fraction of sliding contacts.
    pub sliding_fraction: Real,
}

/// Smallest pressure of a jammed state, as a fraction of a reference
/// state's (the compressed state before shear): a relaxed unjammed packing
/// keeps only rounding-level pressure, many decades below it.
pub const JAMMED_PRESSURE_FRACTION: Real = 1e-3;

/// Smallest coordination number without rattlers of a jammed state: d + 1
/// = 3, the isostatic bound of frictional disks (2 N_c constraints ≥ 3 N
/// degrees of freedom).
pub const JAMMED_MIN_COORDINATION: Real = 3.0;

/// Whether a state of pressure `pressure` and coordination without rattlers
/// `z_without_rattlers` is jammed, against a reference state of pressure
/// `p0`: p > 0, p ≥ [`JAMMED_PRESSURE_FRACTION`] · p₀ and Z ≥
/// [`JAMMED_MIN_COORDINATION`]. A NaN coordination (contact data without
/// the disks) leaves the pressure alone to decide.
///
/// ```
/// use dem_core::observables::is_jammed;
/// assert!(is_jammed(8e-4, 1e-3, 3.4));
/// assert!(!is_jammed(1e-12, 1e-3, 3.4)); // pressure collapsed
/// assert!(!is_jammed(8e-4, 1e-3, 2.9)); // hypostatic
/// assert!(is_jammed(8e-4, 1e-3, f64::NAN)); // coordination unknown
/// ```
pub fn is_jammed(pressure: Real, p0: Real, z_without_rattlers: Real) -> bool {
    pressure > 0.0
        && pressure >= JAMMED_PRESSURE_FRACTION * p0
        && (z_without_rattlers.is_nan() || z_without_rattlers >= JAMMED_MIN_COORDINATION)
}

impl StateSummary {
    /// Whether this state is jammed ([`is_jammed`]) against a reference
    /// state of pressure `p0` (for a sheared packing, its compressed state;
    /// for the compressed state itself, `p0 = 0` tests p > 0 and Z ≥ 3).
    ///
    /// ```
    /// use dem_box::Cell;
    /// use dem_core::{ContactParams, Particles, System, Vector};
    /// // Two touching disks: a pressure, but Z = 1 without rattlers is far below 3.
    /// let p = Particles::new(vec![Vector::new(5.0, 5.0), Vector::new(6.9, 5.0)], vec![1.0, 1.0]).unwrap();
    /// let s = System::new(Cell::square(20.0).unwrap(), p, ContactParams::default(), 0.3).unwrap().summary();
    /// assert!(s.stress.pressure > 0.0 && s.mean_overlap > 0.09);
    /// assert!(!s.is_jammed(0.0));
    /// ```
    pub fn is_jammed(&self, p0: Real) -> bool {
        is_jammed(
            self.stress.pressure,
            p0,
            self.coordination.z_without_rattlers,
        )
    }
}

impl System {
    /// The pairs that overlap at the current positions, with their elastic
    /// forces at rest: a state is always consistent, with or without a
    /// force evaluation since it was built or moved (a new [`System`] has
    /// its stress before any [`System::compute_forces`]). The springs ξ are
    /// those of the last evaluation (0 for a pair not touching then). The
    /// pairs are those of the Verlet list, complete while no disk has moved
    /// more than half the skin since its last build (every force
    /// evaluation rebuilds it when needed).
    ///
    /// ```
    /// use dem_box::Cell;
    /// use dem_core::{ContactParams, Particles, System, Vector};
    /// let p = Particles::new(vec![Vector::new(5.0, 5.0), Vector::new(6.9, 5.0)], vec![1.0, 1.0]).unwrap();
    /// let sys = System::new(Cell::square(20.0).unwrap(), p, ContactParams::default(), 0.3).unwrap();
    /// assert_eq!(sys.contacts().len(), 1);
    /// assert!(sys.stress().pressure > 0.0); // no compute_forces needed
    /// ```
    pub fn contacts(&self) -> Vec<ContactRecord> {
        let p = self.particles();
        let (pos, rad, mass) = (p.positions(), p.radii(), p.mass());
        let params = self.params().without_damping();
        self.neighbors()
            .pairs()
            .filter_map(|s| {
                let (i, j) = (s.i as usize, s.j as usize);
                let r = pos[i] - pos[j] - s.offset;
                let g = ContactGeometry::new(r, rad[i], rad[j])?;
                let mut xi = s.xi;
                let f = contact_force(
                    &params,
                    &g,
                    0.0,
                    0.0,
                    effective_mass(mass[i], mass[j]),
                    &mut xi,
                );
                let sliding = !params.is_frictionless()
                    && f.ft.abs() >= params.mu * f.fn_ * (1.0 - SLIDING_TOLERANCE);
                let mut xi_roll = s.xi_roll;
                let rolling_torque = rolling_torque(&params, &g, f.fn_, &mut xi_roll);
                Some(ContactRecord {
                    i: s.i,
                    j: s.j,
                    image: s.image,
                    branch: r,
                    alpha: fold_angle(g.normal.y.atan2(g.normal.x)),
                    overlap: g.overlap,
                    fn_: f.fn_,
                    ft: f.ft,
                    xi,
                    sliding,
                    xi_roll,
                    rolling_torque,
                })
            })
            .collect()
    }

    /// Stress tensor σ_ab = (1/A) Σ_c F_a l_b of the current contacts.
    pub fn stress(&self) -> Stress {
        stress_of(&self.contacts(), self.cell().area())
    }

    /// Coordination with rattlers removed iteratively (fewer than
    /// `min_contacts` contacts).
    pub fn coordination(&self, min_contacts: usize) -> Coordination {
        coordination_of(&self.contacts(), self.particles().len(), min_contacts)
    }

    /// Packing fraction φ = Σ π R²/A.
    pub fn packing_fraction(&self) -> Real {
        self.particles().disk_area() / self.cell().area()
    }

    /// Everything above for one state. Its means count rounding-level
    /// overlaps too: see [`StateSummary`] and [`StateSummary::is_jammed`].
    pub fn summary(&self) -> StateSummary {
        let contacts = self.contacts();
        let nc = contacts.len();
        let mean = |f: &dyn Fn(&ContactRecord) -> Real| {
            if nc == 0 {
                0.0
            } else {
                contacts.iter().map(f).sum::<Real>() / nc as Real
            }
        };
        StateSummary {
            stress: stress_of(&contacts, self.cell().area()),
            coordination: coordination_of(&contacts, self.particles().len(), 2),
            packing_fraction: self.packing_fraction(),
            mean_overlap: mean(&|c| c.overlap),
            mean_normal_force: mean(&|c| c.fn_),
            sliding_fraction: mean(&|c| if c.sliding { 1.0 } else { 0.0 }),
        }
    }
}

/// σ_ab = (1/A) Σ_c F_a l_b for contact records in a cell of area A.
pub fn stress_of(contacts: &[ContactRecord], area: Real) -> Stress {
    let mut s = DMat2::ZERO;
    for c in contacts {
        let f = c.force();
        // Column-major: s.x_axis = (σ_xx, σ_yx), s.y_axis = (σ_xy, σ_yy).
        s.x_axis += f * c.branch.x;
        s.y_axis += f * c.branch.y;
    }
    s /= area;
    Stress::from_tensor([[s.x_axis.x, s.y_axis.x], [s.x_axis.y, s.y_axis.y]])
}

/// Coordination of `n` disks with the given contacts, removing rattlers
/// (fewer than `min_contacts` contacts) iteratively.
pub fn coordination_of(contacts: &[ContactRecord], n: usize, min_contacts: usize) -> Coordination {
    let mut degree = vec![0usize; n];
    for c in contacts {
        degree[c.i as usize] += 1;
        degree[c.j as usize] += 1;
    }
    let mut rattler = vec![false; n];
    let mut alive: Vec<bool> = vec![true; contacts.len()];
    loop {
        let mut changed = false;
        for a in 0..n {
            if !rattler[a] && degree[a] < min_contacts {
                rattler[a] = true;
                changed = true;
            }
        }
        if !changed {
            break;
        }
        for (k, c) in contacts.iter().enumerate() {
            if alive[k] && (rattler[c.i as usize] || rattler[c.j as usize]) {
                alive[k] = false;
                degree[c.i as usize] -= 1;
                degree[c.j as usize] -= 1;
            }
        }
    }
    let rattlers = rattler.iter().filter(|r| **r).count();
    let remaining = alive.iter().filter(|a| **a).count();
    let z = if n == 0 {
        0.0
    } else {
        2.0 * contacts.len() as Real / n as Real
    };
    let z_without_rattlers = if n == rattlers {
        0.0
    } else {
        2.0 * remaining as Real / (n - rattlers) as Real
    };
    Coordination {
        contacts: contacts.len(),
        z,
        rattlers,
        z_without_rattlers,
        min_contacts,
    }
}
