//! Particle state as a structure of arrays.

use serde::{Deserialize, Serialize};

use crate::error::CoreError;
use crate::math::{Image, Real, Vector};

/// Disks as a structure of arrays: positions, velocities, angles, angular
/// velocities, forces, torques, radii, masses and moments of inertia.
///
/// Disks have areal density 1: m = π R² and I = m R²/2. The number of disks
/// is fixed at construction; the arrays are exposed as slices so their
/// lengths cannot drift apart. `image` counts how often each disk was wrapped
/// across the periodic boundary (LAMMPS' image flags): the unwrapped position
/// is r + h·image.
///
/// ```
/// use dem_core::{Particles, Vector};
/// let p = Particles::new(vec![Vector::ZERO, Vector::X], vec![1.0, 0.5]).unwrap();
/// assert_eq!(p.len(), 2);
/// assert!((p.mass()[0] - std::f64::consts::PI).abs() < 1e-15);
/// assert!((p.inertia()[1] - std::f64::consts::PI * 0.25 * 0.25 / 2.0).abs() < 1e-15);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Particles {
    pos: Vec<Vector>,
    vel: Vec<Vector>,
    theta: Vec<Real>,
    omega: Vec<Real>,
    force: Vec<Vector>,
    torque: Vec<Real>,
    radius: Vec<Real>,
    mass: Vec<Real>,
    inertia: Vec<Real>,
    image: Vec<Image>,
}

/// Mass π R² of a disk of radius `r` (areal density 1).
#[inline]
fn disk_mass(r: Real) -> Real {
    std::f64::consts::PI * r * r
}

/// Moment of inertia m R²/2 of a disk of mass `m` and radius `r`.
#[inline]
fn disk_inertia(m: Real, r: Real) -> Real {
    0.5 * m * r * r
}

/// Relative tolerance of [`Particles::validate`]'s mass and inertia checks.
const MASS_TOLERANCE: Real = 1e-12;

/// A radius must be positive and finite, and its mass and moment of inertia
/// normal numbers (R from about 1e-77 to 1e77), so that no mass, effective
/// mass or inverse inertia is 0, subnormal or infinite.
fn check_radius(index: usize, r: Real) -> Result<(), CoreError> {
    let invalid = |reason| CoreError::InvalidParticle {
        index,
        field: "radius",
        value: r,
        reason,
    };
    if !(r.is_finite() && r > 0.0) {
        return Err(invalid("must be positive and finite"));
    }
    let m = disk_mass(r);
    if !(m.is_normal() && disk_inertia(m, r).is_normal()) {
        return Err(invalid(
            "out of range: its mass π R² or inertia m R²/2 would underflow or overflow",
        ));
    }
    Ok(())
}

/// The first component of `v` that is not finite (or `v.x`).
fn non_finite_component(v: Vector) -> Real {
    if v.x.is_finite() { v.y } else { v.x }
}

impl Particles {
    /// Largest |component| of a periodic image counter that
    /// [`Particles::validate`] accepts (2^28), so that the sums and
    /// differences of counters and pair labels the neighbour list forms
    /// cannot overflow `i32`.
    pub const MAX_IMAGE: i32 = 1 << 28;

    /// Disks at rest with the given positions and radii (density 1).
    ///
    /// Errors: the arrays differ in length, a position is not finite, or a
    /// radius is not positive and finite or so small or large (beyond about
    /// 1e∓77) that its mass or moment of inertia is not a normal number.
    pub fn new(positions: Vec<Vector>, radii: Vec<Real>) -> Result<Particles, CoreError> {
        let n = positions.len();
        if radii.len() != n {
            return Err(CoreError::LengthMismatch {
                what: "radii",
                got: radii.len(),
                expected: n,
            });
        }
        for (i, p) in positions.iter().enumerate() {
            if !p.is_finite() {
                let value = if p.x.is_finite() { p.y } else { p.x };
                return Err(CoreError::InvalidParticle {
                    index: i,
                    field: "position",
                    value,
                    reason: "must be finite",
                });
            }
        }
        for (i, &r) in radii.iter().enumerate() {
            check_radius(i, r)?;
        }
        let mass: Vec<Real> = radii.iter().map(|&r| disk_mass(r)).collect();
        let inertia = mass
            .iter()
            .zip(&radii)
            .map(|(&m, &r)| disk_inertia(m, r))
            .collect();
        Ok(Particles {
            pos: positions,
            vel: vec![Vector::ZERO; n],
            theta: vec![0.0; n],
            omega: vec![0.0; n],
            force: vec![Vector::ZERO; n],
            torque: vec![0.0; n],
            radius: radii,
            mass,
            inertia,
            image: vec![Image::ZERO; n],
        })
    }

    /// Checks every invariant that [`Particles::new`] establishes, for a set
    /// that did not come from it (a deserialised one: serde skips the
    /// constructor): all arrays as long as the positions; positions,
    /// velocities, angles, angular velocities, forces and torques finite;
    /// radii as [`Particles::new`] requires them; masses m = π R² and
    /// moments of inertia I = m R²/2 (density 1) within a relative 1e-12;
    /// image counters within ±[`Particles::MAX_IMAGE`]. The first violation
    /// is a [`CoreError::LengthMismatch`] or [`CoreError::InvalidParticle`]
    /// naming the array or the disk and the field.
    ///
    /// [`System::new`](crate::System::new) and
    /// [`System::from_parts`](crate::System::from_parts) call it.
    ///
    /// ```
    /// use dem_core::{Particles, Vector};
    /// let mut p = Particles::new(vec![Vector::ZERO, Vector::X], vec![1.0, 0.5]).unwrap();
    /// assert!(p.validate().is_ok());
    /// p.velocities_mut()[1].y = f64::NAN;
    /// assert!(p.validate().is_err());
    /// ```
    pub fn validate(&self) -> Result<(), CoreError> {
        let n = self.pos.len();
        let lengths = [
            ("velocities", self.vel.len()),
            ("angles", self.theta.len()),
            ("angular velocities", self.omega.len()),
            ("forces", self.force.len()),
            ("torques", self.torque.len()),
            ("radii", self.radius.len()),
            ("masses", self.mass.len()),
            ("moments of inertia", self.inertia.len()),
            ("images", self.image.len()),
        ];
        for (what, got) in lengths {
            if got != n {
                return Err(CoreError::LengthMismatch {
                    what,
                    got,
                    expected: n,
                });
            }
        }
        let not_finite = |index, field, value| CoreError::InvalidParticle {
            index,
            field,
            value,
            reason: "must be finite",
        };
        let vectors = [
            ("position", &self.pos),
            ("velocity", &self.vel),
            ("force", &self.force),
        ];
        for (field, values) in vectors {
            if let Some((i, v)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(not_finite(i, field, non_finite_component(*v)));
            }
        }
        let scalars = [
            ("angle", &self.theta),
            ("angular velocity", &self.omega),
            ("torque", &self.torque),
        ];
        for (field, values) in scalars {
            if let Some((i, &v)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(not_finite(i, field, v));
            }
        }
        for i in 0..n {
            let r = self.radius[i];
            check_radius(i, r)?;
            let inconsistent = |field, value, reason| CoreError::InvalidParticle {
                index: i,
                field,
                value,
                reason,
            };
            let (m, expected_m) = (self.mass[i], disk_mass(r));
            if m.is_nan() || (m - expected_m).abs() > MASS_TOLERANCE * expected_m {
                return Err(inconsistent("mass", m, "must be π R² (areal density 1)"));
            }
            let (inertia, expected_i) = (self.inertia[i], disk_inertia(m, r));
            if inertia.is_nan() || (inertia - expected_i).abs() > MASS_TOLERANCE * expected_i {
                return Err(inconsistent(
                    "moment of inertia",
                    inertia,
                    "must be m R²/2 (a uniform disk)",
                ));
            }
            // Finite velocities whose kinetic energy overflows (|v| beyond
            // about 1e154) would overflow the damping forces' sums.
            let v = self.vel[i];
            if !(0.5 * m * v.length_squared()).is_finite() {
                return Err(inconsistent(
                    "velocity",
                    if v.x.abs() >= v.y.abs() { v.x } else { v.y },
                    "so large that the kinetic energy ½ m v² overflows",
                ));
            }
            let w = self.omega[i];
            if !(0.5 * inertia * w * w).is_finite() {
                return Err(inconsistent(
                    "angular velocity",
                    w,
                    "so large that the kinetic energy ½ I ω² overflows",
                ));
            }
            let k = self.image[i];
            let beyond = |c: i32| c.unsigned_abs() > Self::MAX_IMAGE.unsigned_abs();
            if beyond(k.x) || beyond(k.y) {
                let value = if beyond(k.x) { k.x } else { k.y };
                return Err(inconsistent(
                    "image",
                    f64::from(value),
                    "periodic image counter beyond ±2^28",
                ));
            }
        }
        Ok(())
    }

    /// Number of disks.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// Whether there are no disks.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Positions r_i.
    pub fn positions(&self) -> &[Vector] {
        &self.pos
    }
    /// Mutable positions.
    pub fn positions_mut(&mut self) -> &mut [Vector] {
        &mut self.pos
    }
    /// Velocities v_i.
    pub fn velocities(&self) -> &[Vector] {
        &self.vel
    }
    /// Mutable velocities.
    pub fn velocities_mut(&mut self) -> &mut [Vector] {
        &mut self.vel
    }
    /// Rotation angles θ_i (counter-clockwise).
    pub fn angles(&self) -> &[Real] {
        &self.theta
    }
    /// Mutable rotation angles.
    pub fn angles_mut(&mut self) -> &mut [Real] {
        &mut self.theta
    }
    /// Angular velocities ω_i.
    pub fn angular_velocities(&self) -> &[Real] {
        &self.omega
    }
    /// Mutable angular velocities.
    pub fn angular_velocities_mut(&mut self) -> &mut [Real] {
        &mut self.omega
    }
    /// Forces F_i of the last evaluation.
    pub fn forces(&self) -> &[Vector] {
        &self.force
    }
    /// Torques T_i of the last evaluation.
    pub fn torques(&self) -> &[Real] {
        &self.torque
    }
    /// Radii R_i.
    pub fn radii(&self) -> &[Real] {
        &self.radius
    }
    /// Masses m_i = π R_i².
    pub fn mass(&self) -> &[Real] {
        &self.mass
    }
    /// Moments of inertia I_i = m_i R_i²/2.
    pub fn inertia(&self) -> &[Real] {
        &self.inertia
    }
    /// Periodic image counters (how often each disk was wrapped).
    pub fn images(&self) -> &[Image] {
        &self.image
    }

    /// Total disk area Σ π R_i².
    pub fn disk_area(&self) -> Real {
        self.mass.iter().sum()
    }

    /// Largest radius (0 for no disks).
    pub fn max_radius(&self) -> Real {
        // Four independent lanes instead of one chain; a maximum does not
        // depend on the order.
        let mut m = [0.0; 4];
        let mut chunks = self.radius.chunks_exact(4);
        for c in &mut chunks {
            for k in 0..4 {
                m[k] = Real::max(m[k], c[k]);
            }
        }
        for &r in chunks.remainder() {
            m[0] = Real::max(m[0], r);
        }
        Real::max(Real::max(m[0], m[1]), Real::max(m[2], m[3]))
    }

    /// Sets every velocity and angular velocity to zero.
    pub fn stop(&mut self) {
        self.vel.fill(Vector::ZERO);
        self.omega.fill(0.0);
    }

    /// Kinetic energy Σ ½ m v² + ½ I ω².
    pub fn kinetic_energy(&self) -> Real {
        let mut e = 0.0;
        for i in 0..self.len() {
            e += 0.5 * self.mass[i] * self.vel[i].length_squared()
                + 0.5 * self.inertia[i] * self.omega[i] * self.omega[i];
        }
        e
    }

    /// Split borrows of every array at once, for integrators and relaxers.
    pub fn view_mut(&mut self) -> ParticlesMut<'_> {
        ParticlesMut {
            pos: &mut self.pos,
            vel: &mut self.vel,
            theta: &mut self.theta,
            omega: &mut self.omega,
            force: &self.force,
            torque: &self.torque,
            radius: &self.radius,
            mass: &self.mass,
            inertia: &self.inertia,
        }
    }

    /// The forces and torques, for the force kernel to write.
    pub(crate) fn forces_mut(&mut self) -> (&mut [Vector], &mut [Real]) {
        (&mut self.force, &mut self.torque)
    }

    /// Sets the periodic image counters (e.g. LAMMPS image flags). Errors:
    /// a length other than the number of disks.
    pub fn set_images(&mut self, images: Vec<Image>) -> Result<(), CoreError> {
        if images.len() != self.len() {
            return Err(CoreError::LengthMismatch {
                what: "images",
                got: images.len(),
                expected: self.len(),
            });
        }
        self.image = images;
        Ok(())
    }

    pub(crate) fn images_mut(&mut self) -> &mut [Image] {
        &mut self.image
    }
}

/// Simultaneous borrows of all particle arrays: the state to advance
/// mutably, forces and constants read-only.
#[derive(Debug)]
pub struct ParticlesMut<'a> {
    /// Positions.
    pub pos: &'a mut [Vector],
    /// Velocities.
    pub vel: &'a mut [Vector],
    /// Angles.
    pub theta: &'a mut [Real],
    /// Angular velocities.
    pub omega: &'a mut [Real],
    /// Forces of the last evaluation.
    pub force: &'a [Vector],
    /// Torques of the last evaluation.
    pub torque: &'a [Real],
    /// Radii.
    pub radius: &'a [Real],
    /// Masses.
    pub mass: &'a [Real],
    /// Moments of inertia.
    pub inertia: &'a [Real],
}

impl<'a> ParticlesMut<'a> {
    /// Number of disks in the view.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// Whether the view holds no disk.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// The drift r ← r + Δt v, θ ← θ + Δt ω of every disk of the view.
    ///
    /// ```
    /// use dem_core::{Particles, Vector};
    /// let mut p = Particles::new(vec![Vector::ZERO], vec![1.0]).unwrap();
    /// let mut q = p.view_mut();
    /// (q.vel[0], q.omega[0]) = (Vector::new(1.0, -2.0), 3.0);
    /// q.drift(0.5);
    /// assert_eq!((q.pos[0], q.theta[0]), (Vector::new(0.5, -1.0), 1.5));
    /// ```
    pub fn drift(&mut self, dt: Real) {
        for (x, v) in self.pos.iter_mut().zip(&*self.vel) {
            *x += dt * *v;
        }
        for (th, w) in self.theta.iter_mut().zip(&*self.omega) {
            *th += dt * *w;
        }
    }

    /// Splits the view into consecutive views of `size` disks (the last may
    /// be shorter), for chunked parallel passes.
    ///
    /// ```
    /// use dem_core::{Particles, Vector};
    /// let mut p = Particles::new(vec![Vector::ZERO; 5], vec![1.0; 5]).unwrap();
    /// let lens: Vec<usize> = p.view_mut().into_chunks(2).iter().map(|c| c.len()).collect();
    /// assert_eq!(lens, [2, 2, 1]);
    /// ```
    pub fn into_chunks(self, size: usize) -> Vec<ParticlesMut<'a>> {
        let size = size.max(1);
        let mut out = Vec::with_capacity(self.len().div_ceil(size));
        let mut rest = self;
        while !rest.is_empty() {
            let k = size.min(rest.len());
            let (pos, pos_tail) = rest.pos.split_at_mut(k);
            let (vel, vel_tail) = rest.vel.split_at_mut(k);
            let (theta, theta_tail) = rest.theta.split_at_mut(k);
            let (omega, omega_tail) = rest.omega.split_at_mut(k);
            let (force, force_tail) = rest.force.split_at(k);
            let (torque, torque_tail) = rest.torque.split_at(k);
            let (radius, radius_tail) = rest.radius.split_at(k);
            let (mass, mass_tail) = rest.mass.split_at(k);
            let (inertia, inertia_tail) = rest.inertia.split_at(k);
            out.push(ParticlesMut {
                pos,
                vel,
                theta,
                omega,
                force,
                torque,
                radius,
                mass,
                inertia,
            });
            rest = ParticlesMut {
                pos: pos_tail,
                vel: vel_tail,
                theta: theta_tail,
                omega: omega_tail,
                force: force_tail,
                torque: torque_tail,
                radius: radius_tail,
                mass: mass_tail,
                inertia: inertia_tail,
            };
        }
        out
    }
}
