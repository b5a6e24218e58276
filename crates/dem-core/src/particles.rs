//! Particle state as a structure of arrays.

use serde::{Deserialize, Serialize};

use crate::CoreError;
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

impl Particles {
    /// Disks at rest with the given positions and radii (density 1).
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
            if !(r.is_finite() && r > 0.0) {
                return Err(CoreError::InvalidParticle {
                    index: i,
                    field: "radius",
                    value: r,
                    reason: "must be positive and finite",
                });
            }
        }
        let mass: Vec<Real> = radii.iter().map(|r| std::f64::consts::PI * r * r).collect();
        let inertia = mass
            .iter()
            .zip(&radii)
            .map(|(m, r)| 0.5 * m * r * r)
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

    /// Sets the periodic image counters (e.g. LAMMPS image flags).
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
