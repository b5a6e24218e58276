//! A simulation state: cell, disks, contact law, neighbour list and the
//! force evaluator, each the owner of its part.
//!
//! ## Invariants
//! - Everything a system is built from is checked on the way in
//!   ([`System::new`], [`System::from_parts`]): no corrupt value reaches the
//!   force kernel.
//! - The list belongs to these disks: their indices, wrap counters and
//!   angles are the ones its pairs and history refer to.

use dem_box::{AffineMap, Cell, CellError};
use serde::{Deserialize, Serialize};

use crate::contact_law::ContactParams;
use crate::error::CoreError;
use crate::forces::{DiskUpdate, Evaluator, ForceTotals};
use crate::history::ContactHistory;
use crate::math::Real;
use crate::neighbors::NeighborList;
use crate::pair_list::NeighborPair;
use crate::particles::{Particles, ParticlesMut};

/// Whether the contact dashpots act in a force evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Dashpots {
    /// Spring–dashpot forces with the law's γ_n, γ_t.
    On,
    /// Elastic forces only (γ_n = γ_t = 0), as relaxers use.
    Off,
}

/// A 2D periodic packing of frictional disks with its contact history.
///
/// ```
/// use dem_box::Cell;
/// use dem_core::{ContactParams, Dashpots, Particles, System, Vector};
/// // Two unit disks overlapping by 0.1 along x.
/// let cell = Cell::square(20.0).unwrap();
/// let p = Particles::new(vec![Vector::new(5.0, 5.0), Vector::new(6.9, 5.0)], vec![1.0, 1.0]).unwrap();
/// let mut sys = System::new(cell, p, ContactParams::default(), 0.3).unwrap();
/// sys.compute_forces(Dashpots::Off).unwrap();
/// assert!((sys.particles().forces()[0].x + 0.1).abs() < 1e-12); // pushed to −x
/// assert!((sys.particles().forces()[1].x - 0.1).abs() < 1e-12);
/// ```
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct System {
    cell: Cell,
    particles: Particles,
    params: ContactParams,
    neighbors: NeighborList,
    /// The force evaluator's workspace (scratch, rebuilt on demand).
    #[serde(skip)]
    forces: Evaluator,
}

impl System {
    /// A system with Verlet skin `skin` (0.3 r̄ is a good default for
    /// quasi-static work).
    ///
    /// Errors (typed, never a panic or a NaN later): invalid contact
    /// parameters or skin, a cell or particle set that fails
    /// [`Cell::validate`] or [`Particles::validate`], a cell narrower than
    /// the largest disk diameter plus the skin
    /// ([`CoreError::CellTooSmall`]), a disk more than 2^20 cell lengths
    /// outside the cell, and two disks at the same position
    /// ([`CoreError::CoincidentDisks`]).
    pub fn new(
        cell: Cell,
        particles: Particles,
        params: ContactParams,
        skin: Real,
    ) -> Result<System, CoreError> {
        params.validate()?;
        cell.validate()?;
        particles.validate()?;
        let mut sys = System {
            cell,
            particles,
            params,
            neighbors: NeighborList::new(skin)?,
            forces: Evaluator::default(),
        };
        sys.neighbors.rebuild(&sys.cell, &mut sys.particles)?;
        Ok(sys)
    }

    /// The periodic cell.
    pub fn cell(&self) -> &Cell {
        &self.cell
    }

    /// The disks.
    pub fn particles(&self) -> &Particles {
        &self.particles
    }

    /// The disks, mutably (positions, velocities and angles may be changed
    /// freely: the spring increments come from displacements).
    pub fn particles_mut(&mut self) -> &mut Particles {
        &mut self.particles
    }

    /// The contact law.
    pub fn params(&self) -> &ContactParams {
        &self.params
    }

    /// Replaces the contact law.
    pub fn set_params(&mut self, params: ContactParams) -> Result<(), CoreError> {
        params.validate()?;
        self.params = params;
        Ok(())
    }

    /// The neighbour list and contact history.
    pub fn neighbors(&self) -> &NeighborList {
        &self.neighbors
    }

    /// The contact number z_i of every disk at the last force evaluation
    /// (its touching pairs, rattlers included), in disk order; the same on
    /// any pool.
    ///
    /// ```
    /// use dem_box::Cell;
    /// use dem_core::{ContactParams, Dashpots, Particles, System, Vector};
    /// // Three disks in a row, each touching the next.
    /// let p = Particles::new(
    ///     vec![Vector::new(2.0, 5.0), Vector::new(3.9, 5.0), Vector::new(5.8, 5.0)],
    ///     vec![1.0; 3],
    /// ).unwrap();
    /// let mut sys = System::new(Cell::square(20.0).unwrap(), p, ContactParams::default(), 0.3).unwrap();
    /// sys.compute_forces(Dashpots::Off).unwrap();
    /// assert_eq!(sys.contacts_per_disk(), vec![1, 2, 1]);
    /// ```
    pub fn contacts_per_disk(&self) -> Vec<u32> {
        self.neighbors.contacts_per_disk(self.particles.len())
    }

    /// Rebuilds the neighbour list if the displacement bound requires it;
    /// returns whether it did.
    pub fn update_neighbors(&mut self) -> Result<bool, CoreError> {
        if self.neighbors.needs_rebuild(&self.cell, &self.particles) {
            self.neighbors.rebuild(&self.cell, &mut self.particles)?;
            Ok(true)
        } else {
            Ok(false)
        }
    }

    /// Forces a neighbour rebuild now (wrapping every disk into the cell).
    pub fn rebuild_neighbors(&mut self) -> Result<(), CoreError> {
        self.neighbors.rebuild(&self.cell, &mut self.particles)
    }

    /// Evaluates forces and torques on every disk, updating the tangential
    /// springs from the displacements since the last evaluation.
    ///
    /// Evaluating twice at the same configuration gives the same forces:
    /// the second spring increment is zero.
    ///
    /// Returns the number of contacts and the sum of their normal forces,
    /// reduced in a fixed order (bit-identical for any thread count).
    pub fn compute_forces(&mut self, dashpots: Dashpots) -> Result<ForceTotals, CoreError> {
        self.update_and_compute_forces(None, dashpots)
    }

    /// Moves every disk by r ← r + Δt v, θ ← θ + Δt ω with its current
    /// velocities, then evaluates the forces as [`System::compute_forces`]
    /// does. The drift runs inside the evaluation's packing pass (one read
    /// of the disks instead of two); the result is that of a separate drift
    /// followed by [`System::compute_forces`], bit for bit. A non-finite Δt
    /// is [`CoreError::InvalidParameter`].
    ///
    /// ```
    /// use dem_box::Cell;
    /// use dem_core::{ContactParams, Dashpots, Particles, System, Vector};
    /// let p = Particles::new(vec![Vector::new(5.0, 5.0), Vector::new(7.0, 5.0)], vec![1.0, 1.0]).unwrap();
    /// let mut sys = System::new(Cell::square(20.0).unwrap(), p, ContactParams::default(), 0.3).unwrap();
    /// sys.particles_mut().velocities_mut()[1] = Vector::new(-1.0, 0.0);
    /// sys.drift_and_compute_forces(0.1, Dashpots::Off).unwrap();
    /// assert_eq!(sys.particles().positions()[1], Vector::new(6.9, 5.0));
    /// assert!((sys.particles().forces()[1].x - 0.1).abs() < 1e-12); // k_n δ, δ = 0.1
    /// assert!(sys.drift_and_compute_forces(f64::NAN, Dashpots::Off).is_err());
    /// ```
    pub fn drift_and_compute_forces(
        &mut self,
        dt: Real,
        dashpots: Dashpots,
    ) -> Result<ForceTotals, CoreError> {
        if !dt.is_finite() {
            return Err(CoreError::InvalidParameter {
                name: "dt",
                value: dt,
                reason: "must be finite",
            });
        }
        let drift = move |_: usize, q: &mut ParticlesMut<'_>| q.drift(dt);
        self.update_and_compute_forces(Some(&drift), dashpots)
    }

    /// Applies `update` to every disk, run by run inside the packing pass
    /// of the evaluation ([`DiskUpdate`]: called with each run's first
    /// index, once for every disk), then evaluates the forces as
    /// [`System::compute_forces`] does. An integrator's kicks and drift
    /// placed here read the disks from memory once per step instead of
    /// twice, with the arithmetic of separate passes; `None` is
    /// [`System::compute_forces`].
    ///
    /// ```
    /// use dem_box::Cell;
    /// use dem_core::{ContactParams, Dashpots, Particles, ParticlesMut, System, Vector};
    /// let p = Particles::new(vec![Vector::new(5.0, 5.0), Vector::new(7.0, 5.0)], vec![1.0; 2]).unwrap();
    /// let mut sys = System::new(Cell::square(20.0).unwrap(), p, ContactParams::default(), 0.3).unwrap();
    /// // Moves disk i by −0.1 i along x, from its global index.
    /// let shift = |first: usize, q: &mut ParticlesMut<'_>| {
    ///     for (k, x) in q.pos.iter_mut().enumerate() {
    ///         x.x -= 0.1 * (first + k) as f64;
    ///     }
    /// };
    /// sys.update_and_compute_forces(Some(&shift), Dashpots::Off).unwrap();
    /// assert_eq!(sys.particles().positions()[1], Vector::new(6.9, 5.0));
    /// assert!((sys.particles().forces()[0].x + 0.1).abs() < 1e-12); // k_n δ, δ = 0.1
    /// ```
    pub fn update_and_compute_forces(
        &mut self,
        update: Option<&DiskUpdate<'_>>,
        dashpots: Dashpots,
    ) -> Result<ForceTotals, CoreError> {
        let params = match dashpots {
            Dashpots::On => self.params,
            Dashpots::Off => self.params.without_damping(),
        };
        self.forces.evaluate(
            &mut self.neighbors,
            &self.cell,
            &mut self.particles,
            &params,
            update,
        )
    }

    /// Deforms the cell with `step` (any dem-box deformation), maps every
    /// disk affinely with it, and returns the map. The affine displacement
    /// loads the tangential springs at the next evaluation.
    ///
    /// ```
    /// use dem_box::Cell;
    /// use dem_core::{ContactParams, Particles, System, Vector};
    /// let p = Particles::new(vec![Vector::new(2.0, 2.0)], vec![1.0]).unwrap();
    /// let mut sys = System::new(Cell::square(10.0).unwrap(), p, ContactParams::default(), 0.3).unwrap();
    /// sys.deform(|c| c.scale(0.5)).unwrap();
    /// assert_eq!(sys.particles().positions()[0], Vector::new(1.0, 1.0));
    /// ```
    pub fn deform(
        &mut self,
        step: impl FnOnce(&mut Cell) -> Result<AffineMap, CellError>,
    ) -> Result<AffineMap, CoreError> {
        let mut cell = self.cell.clone();
        let map = step(&mut cell)?;
        // The relabelling (which may fail) first, so that an error leaves
        // the system unchanged; it does not depend on the positions.
        if let Some(flip) = &map.flip {
            self.neighbors.apply_flip(flip, &mut self.particles)?;
        }
        self.cell = cell;
        for r in self.particles.positions_mut() {
            *r = map.apply(*r);
        }
        self.neighbors.refresh_offsets(&self.cell);
        Ok(map)
    }

    /// Scales the cell and the disks isotropically (radii fixed) to packing
    /// fraction φ = `phi`: with the disks' area A_d = Σ_i π R_i², the cell
    /// area becomes A = A_d/φ, every length scaling by λ = √(A/A₀)
    /// ([`Cell::scale_to_packing_fraction`], through [`System::deform`]).
    /// A φ that is not positive and finite, or a cell that would become
    /// degenerate, is an error and leaves the system unchanged.
    ///
    /// ```
    /// use dem_box::Cell;
    /// use dem_core::{ContactParams, Particles, System, Vector};
    /// // Two unit disks (A_d = 2π) in a 10 × 10 cell: φ = 2π/100.
    /// let p = Particles::new(vec![Vector::new(2.0, 2.0), Vector::new(6.0, 6.0)], vec![1.0; 2]).unwrap();
    /// let mut sys = System::new(Cell::square(10.0).unwrap(), p, ContactParams::default(), 0.3).unwrap();
    /// let map = sys.scale_to_packing_fraction(0.5).unwrap();
    /// // A = 2π/0.5 = 4π, so L = 2√π and λ = 2√π/10.
    /// let lambda = 2.0 * std::f64::consts::PI.sqrt() / 10.0;
    /// assert!((sys.cell().area() - 4.0 * std::f64::consts::PI).abs() < 1e-12);
    /// assert!((sys.packing_fraction() - 0.5).abs() < 1e-15);
    /// assert!((map.gradient.x_axis.x - lambda).abs() < 1e-15);
    /// assert!((sys.particles().positions()[1].x - 6.0 * lambda).abs() < 1e-12);
    /// assert!(sys.scale_to_packing_fraction(-0.5).is_err());
    /// assert!((sys.packing_fraction() - 0.5).abs() < 1e-15);
    /// ```
    pub fn scale_to_packing_fraction(&mut self, phi: Real) -> Result<AffineMap, CoreError> {
        let disk_area = self.particles.disk_area();
        self.deform(|c| c.scale_to_packing_fraction(phi, disk_area))
    }

    /// Re-references every touching contact's spring to its current branch
    /// vector: the stored normal n_prev becomes (r_i − r_j − h k)/d, so the
    /// motion since the last force evaluation (e.g. the affine map of a
    /// [`System::deform`]) never loads the tangential springs, which then
    /// grow only from the relaxation that follows. This is what a
    /// LAMMPS-style protocol does: `fix deform … remap x` moves positions but
    /// not velocities, and `gran/hooke/history` integrates ξ from relative
    /// velocities, so the affine turn of a branch vector never reaches ξ.
    /// The springs ξ themselves are kept.
    ///
    /// ```
    /// use dem_box::Cell;
    /// use dem_core::{ContactParams, Dashpots, Particles, System, Vector};
    /// // Two touching disks on a diagonal: pure shear turns their branch vector.
    /// let p = Particles::new(
    ///     vec![Vector::new(5.0, 5.0), Vector::new(6.3, 6.3)],
    ///     vec![1.0, 1.0],
    /// )
    /// .unwrap();
    /// let mut sys = System::new(Cell::square(20.0).unwrap(), p, ContactParams::default(), 0.3).unwrap();
    /// sys.compute_forces(Dashpots::Off).unwrap();
    /// sys.deform(|c| c.pure_shear_to_aspect(0.99)).unwrap();
    /// sys.rereference_springs();
    /// sys.compute_forces(Dashpots::Off).unwrap();
    /// assert_eq!(sys.history()[0].xi, 0.0);
    /// ```
    pub fn rereference_springs(&mut self) {
        self.neighbors.refresh_offsets(&self.cell);
        self.neighbors
            .rereference_normals(self.particles.positions());
    }

    /// The history of every touching contact (for snapshots).
    pub fn history(&self) -> Vec<ContactHistory> {
        self.neighbors.history(&self.particles)
    }

    /// Rebuilds a system from stored parts: cell, disks (with their wrap
    /// counters) and contact history.
    ///
    /// Stored parts may be corrupt, and deserialisation skips the
    /// constructors' checks, so everything is checked as [`System::new`]
    /// checks it, and the history with [`ContactHistory::validate`]
    /// (indices i < j < N, finite ξ, unit normals, no duplicates): any
    /// violation is a typed error, never a panic or a NaN later.
    pub fn from_parts(
        cell: Cell,
        particles: Particles,
        params: ContactParams,
        skin: Real,
        history: &[ContactHistory],
    ) -> Result<System, CoreError> {
        params.validate()?;
        cell.validate()?;
        particles.validate()?;
        let mut particles = particles;
        let mut neighbors = NeighborList::restored(skin, history, &particles)?;
        neighbors.rebuild(&cell, &mut particles)?;
        Ok(System {
            cell,
            particles,
            params,
            neighbors,
            forces: Evaluator::default(),
        })
    }

    /// The tangent stiffnesses (∂f_n/∂δ, ∂f_t/∂ξ) of a typical contact of
    /// this state ([`ContactParams::tangent_stiffnesses`]): (k_n, k_t) for
    /// the linear law; for Hertz–Mindlin, at the mean stiffness factor
    /// ā = ⟨√(R* δ)⟩ of the touching pairs of the last evaluation (ā = 1
    /// without contacts, where no force acts). Relaxers scale their
    /// inertia and time steps with it.
    ///
    /// ```
    /// use dem_box::Cell;
    /// use dem_core::{ContactParams, Dashpots, Particles, System, Vector};
    /// let p = Particles::new(vec![Vector::new(2.0, 2.0), Vector::new(3.9, 2.0)], vec![1.0; 2]).unwrap();
    /// let law = ContactParams::hertz_mindlin(1.5, 0.0, 0.5).unwrap();
    /// let mut sys = System::new(Cell::square(10.0).unwrap(), p, law, 0.3).unwrap();
    /// sys.compute_forces(Dashpots::Off).unwrap();
    /// let a = (0.5f64 * 0.1).sqrt(); // R* = 1/2, δ = 0.1
    /// let (kn, kt) = sys.contact_stiffnesses();
    /// assert!((kn - 1.5 * a).abs() < 1e-15 && (kt - 1.5 * a).abs() < 1e-15);
    /// ```
    pub fn contact_stiffnesses(&self) -> (Real, Real) {
        if self.params.law.is_linear() {
            return self.params.tangent_stiffnesses(1.0);
        }
        let (count, sum) = self
            .touching_pairs()
            .fold((0usize, 0.0), |(n, s), (_, delta, reduced)| {
                (n + 1, s + self.params.stiffness_factor(delta, reduced))
            });
        let mean = if count == 0 { 1.0 } else { sum / count as Real };
        self.params.tangent_stiffnesses(mean)
    }

    /// The pairs touching at the last evaluation, each with its overlap δ
    /// (at the current positions, 0 if they have parted since) and its
    /// reduced radius R* = R_i R_j/(R_i + R_j).
    fn touching_pairs(&self) -> impl Iterator<Item = (NeighborPair, Real, Real)> + '_ {
        let pos = self.particles.positions();
        let rad = self.particles.radii();
        self.neighbors.pairs().filter(|p| p.touching).map(move |p| {
            let (i, j) = (p.i as usize, p.j as usize);
            let d = (pos[i] - pos[j] - p.offset).length();
            let delta = (rad[i] + rad[j] - d).max(0.0);
            let reduced = rad[i] * rad[j] / (rad[i] + rad[j]);
            (p, delta, reduced)
        })
    }

    /// Elastic energy of the touching contacts,
    /// Σ_c [`ContactParams::elastic_energy`] (Σ_c ½ k_n δ² + ½ k_t ξ² for
    /// the linear law) plus the rolling springs' ½ k_r s ξ_r².
    pub fn elastic_energy(&self) -> Real {
        self.touching_pairs()
            .map(|(p, delta, reduced)| {
                let rolling = if p.xi_roll != 0.0 {
                    let s = self.params.stiffness_factor(delta, reduced);
                    0.5 * self.params.kr() * s * p.xi_roll * p.xi_roll
                } else {
                    0.0
                };
                self.params.elastic_energy(delta, reduced, p.xi) + rolling
            })
            .sum()
    }
}
