//! The Verlet neighbour list with skin: which pairs are close enough to
//! touch before the next rebuild, when that rebuild is due, and the contact
//! history the pairs carry.
//!
//! The list holds every pair closer than the cut-off r_c = 2 R_max + skin
//! ([`crate::search`] finds them), in the block order of
//! [`crate::pair_list`], each with its contact history
//! ([`crate::history`]). [`NeighborList`] composes those owners and adds
//! what only the list knows: the skin and cut-off, the positions and cell
//! of the last build, and the build count.
//!
//! ## Checks at a rebuild
//! A rebuild is where every pair is visited anyway, so it is where the list
//! rejects what would make the force kernel produce NaN, keeping the kernel
//! itself free of tests: two disks at zero distance
//! ([`CoreError::CoincidentDisks`]: a contact without a normal), a disk more
//! than 2^20 cell lengths outside the cell or whose image counter would
//! overflow, a cell narrower than the cut-off (also when its width is
//! NaN), and history entries naming disks that do not exist.
//!
//! ## Rebuild criterion
//! With s⁰ and h⁰ the fractional positions and cell at the last build, the
//! change of any pair vector is bounded by
//! |Δr_ij| ≤ 2 max_i |r_i − h s⁰_i| + ‖h (h⁰)⁻¹ − I‖ r_c,
//! so the list is rebuilt when that bound reaches the skin. Affine steps
//! therefore count as displacement.
//!
//! ## Invariants
//! - Until the bound above reaches the skin, every pair of disks that
//!   overlap is in the list (it held every pair within r_c at the build).
//! - The references s⁰, h⁰ are the wrapped positions and the cell of the
//!   last build; `force_rebuild` makes the next evaluation rebuild whatever
//!   the disks did (a restored history, a Lees–Edwards flip).
//! - The contact history survives rebuilds: the touching pairs' history is
//!   keyed by (i, j, K) before the rebuild and handed to the new pairs.

use dem_box::{Cell, FlipEvent};
use glam::DMat2;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::CoreError;
use crate::history::{CarriedHistory, ContactHistory, ReferenceAngles};
use crate::math::{Image, Real, Vector};
use crate::pair_list::{MAX_DISKS, NeighborPair, PairList};
use crate::particles::Particles;
use crate::reduce::runs_serially;
use crate::search::find_pairs;

/// Verlet list with skin and the contact history it carries.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct NeighborList {
    skin: Real,
    /// The cut-off r_c = 2 R_max + skin of the last build.
    cutoff: Real,
    /// The pairs in block order, with the per-contact history.
    pairs: PairList,
    /// θ of every disk at the last evaluation (the per-disk history).
    angles: ReferenceAngles,
    /// Fractional positions s⁰ of the disks at the last build.
    ref_frac: Vec<Vector>,
    /// The cell h⁰ of the last build (`None` before the first).
    ref_cell: Option<Cell>,
    /// Whether the next evaluation must rebuild whatever the disks did.
    force_rebuild: bool,
    builds: u64,
}

impl NeighborList {
    /// An empty list with the given skin; it is built on first use.
    pub fn new(skin: Real) -> Result<NeighborList, CoreError> {
        if !(skin.is_finite() && skin > 0.0) {
            return Err(CoreError::InvalidParameter {
                name: "skin",
                value: skin,
                reason: "must be positive and finite",
            });
        }
        Ok(NeighborList {
            skin,
            cutoff: 0.0,
            pairs: PairList::empty(),
            angles: ReferenceAngles::default(),
            ref_frac: Vec::new(),
            ref_cell: None,
            force_rebuild: true,
            builds: 0,
        })
    }

    /// An unbuilt list with skin `skin` carrying the stored `history`, with
    /// the disks' current angles as the reference of their rotations (see
    /// [`NeighborList::restore_history`] for the checks).
    pub(crate) fn restored(
        skin: Real,
        history: &[ContactHistory],
        particles: &Particles,
    ) -> Result<NeighborList, CoreError> {
        let mut list = NeighborList::new(skin)?;
        list.restore_history(history, particles)?;
        list.angles.set(particles.angles());
        Ok(list)
    }

    /// The skin.
    pub fn skin(&self) -> Real {
        self.skin
    }

    /// The list cut-off r_c = 2 R_max + skin of the last build.
    pub fn cutoff(&self) -> Real {
        self.cutoff
    }

    /// Pairs of the list, with their history, in the block order of
    /// `pair_list`.
    ///
    /// ```
    /// use dem_box::Cell;
    /// use dem_core::{ContactParams, Dashpots, Particles, System, Vector};
    ///
    /// let cell = Cell::rectangular(10.0, 10.0)?;
    /// let p = Particles::new(vec![Vector::new(1.0, 5.0), Vector::new(9.2, 5.0)], vec![1.0, 1.0])?;
    /// let mut sys = System::new(cell, p, ContactParams::default(), 0.3)?;
    /// sys.compute_forces(Dashpots::Off)?;
    /// // The disks touch across the boundary: r_01 = r_0 − r_1 − h k, k = (−1, 0).
    /// let pairs: Vec<_> = sys.neighbors().pairs().collect();
    /// assert_eq!(pairs.len(), 1);
    /// assert!(pairs[0].touching);
    /// assert_eq!(pairs[0].offset, Vector::new(-10.0, 0.0));
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn pairs(&self) -> impl ExactSizeIterator<Item = NeighborPair> + '_ {
        self.pairs.view()
    }

    /// How many times the list was built.
    pub fn builds(&self) -> u64 {
        self.builds
    }

    /// Number of touching pairs at the last evaluation.
    pub fn touching(&self) -> usize {
        self.pairs.touching()
    }

    /// The touching pairs of each of the `n` disks at the last evaluation.
    pub(crate) fn contacts_per_disk(&self, n: usize) -> Vec<u32> {
        self.pairs.contacts_per_disk(n)
    }

    /// The history of every touching contact, in list order.
    pub fn history(&self, particles: &Particles) -> Vec<ContactHistory> {
        self.pairs.history(particles.images()).collect()
    }

    /// Replaces the history by `history` (e.g. from a snapshot) and forces a
    /// rebuild that attaches it to the new pairs.
    ///
    /// The history is checked first (see [`ContactHistory::validate`]):
    /// every entry names two disks i < j of `particles`, has a finite spring
    /// ξ, a unit normal and an image label within
    /// ±[`Particles::MAX_IMAGE`], and no contact appears twice. An invalid
    /// history is a [`CoreError::InvalidHistory`] and leaves the list as it
    /// was.
    pub fn restore_history(
        &mut self,
        history: &[ContactHistory],
        particles: &Particles,
    ) -> Result<(), CoreError> {
        ContactHistory::validate(history, particles)?;
        // Only the rebuild this forces gives the pairs lattice vectors and
        // blocks: until then they are all cross pairs at h k = 0.
        self.pairs = PairList::restored(history, particles.images(), particles.mass());
        self.force_rebuild = true;
        Ok(())
    }

    /// Computes the cached lattice vectors h k of the cross pairs for `cell`
    /// (at a build and after the cell changed).
    pub(crate) fn refresh_offsets(&mut self, cell: &Cell) {
        self.pairs.refresh_offsets(cell);
    }

    /// Points every touching pair's stored normal along its current branch
    /// vector r_i − r_j − h k, so that the displacement since the last
    /// evaluation does not enter the next spring increment (the offsets must
    /// be current: call after [`NeighborList::refresh_offsets`]).
    pub(crate) fn rereference_normals(&mut self, positions: &[Vector]) {
        self.pairs.rereference_normals(positions);
    }

    /// Relabels images after a Lees–Edwards flip and schedules a rebuild.
    /// A label that would overflow is an error, and then nothing changes.
    pub(crate) fn apply_flip(
        &mut self,
        flip: &FlipEvent,
        particles: &mut Particles,
    ) -> Result<(), CoreError> {
        let transform = |k: Image| {
            flip.shift
                .checked_mul(k.y)
                .and_then(|s| s.checked_add(k.x))
                .map(|x| Image::new(x, k.y))
        };
        let pairs = self.pairs.relabelled_images(transform);
        let disks: Option<Vec<Image>> = particles.images().iter().map(|&k| transform(k)).collect();
        let (Some(pairs), Some(disks)) = (pairs, disks) else {
            return Err(CoreError::InvalidParameter {
                name: "flip shift",
                value: f64::from(flip.shift),
                reason: "relabelling the periodic images would overflow",
            });
        };
        self.pairs.set_images(pairs);
        particles.images_mut().copy_from_slice(&disks);
        self.force_rebuild = true;
        Ok(())
    }

    /// Whether the list must be rebuilt before the next evaluation.
    pub fn needs_rebuild(&self, cell: &Cell, particles: &Particles) -> bool {
        let Some(limit) = self.displacement_limit(cell, particles) else {
            return true;
        };
        let h = cell.matrix();
        let count = |(r, s0): (&[Vector], &[Vector])| {
            r.iter()
                .zip(s0)
                .map(|(r, s0)| moved_beyond(*r, *s0, h, limit) as usize)
                .sum::<usize>()
        };
        const CHUNK: usize = 4096;
        let pos = particles.positions();
        let moved = if runs_serially(pos.len()) {
            count((pos, &self.ref_frac))
        } else {
            pos.par_chunks(CHUNK)
                .zip(self.ref_frac.par_chunks(CHUNK))
                .map(count)
                .sum()
        };
        moved > 0
    }

    /// The bound on |r_i − h s⁰_i|² below which every disk may stay without
    /// a rebuild, or `None` if the list must be rebuilt whatever the disks
    /// did (never built, forced, radii or cell strain beyond the skin).
    pub(crate) fn displacement_limit(&self, cell: &Cell, particles: &Particles) -> Option<Real> {
        if !self.covers_radius(particles.max_radius()) {
            return None;
        }
        self.strain_limit(cell, particles.len())
    }

    /// Whether the cutoff still covers two disks of radius `rmax` and the
    /// skin (the radii of the disks may have been replaced since the build).
    pub(crate) fn covers_radius(&self, rmax: Real) -> bool {
        self.cutoff >= 2.0 * rmax + self.skin * (1.0 - 1e-12)
    }

    /// [`NeighborList::displacement_limit`] without the radius test, for `n`
    /// disks (the packing pass tests the radii it reads).
    pub(crate) fn strain_limit(&self, cell: &Cell, n: usize) -> Option<Real> {
        let ref_cell = self.ref_cell.as_ref()?;
        if self.force_rebuild || self.ref_frac.len() != n {
            return None;
        }
        let strain = cell.matrix() * ref_cell.inverse() - DMat2::IDENTITY;
        let strain_norm = (strain.x_axis.length_squared() + strain.y_axis.length_squared()).sqrt();
        // 2 max|Δr| + ‖ε‖ r_c ≥ skin  ⇔  max|Δr|² ≥ ((skin − ‖ε‖ r_c)/2)².
        let margin = 0.5 * (self.skin - strain_norm * self.cutoff);
        if margin.is_nan() || margin <= 0.0 {
            return None;
        }
        Some(margin * margin)
    }

    /// Whether the list holds its per-disk references (positions at the
    /// build, angles at the last evaluation) for `n` disks.
    pub(crate) fn is_initialised(&self, n: usize) -> bool {
        self.ref_frac.len() == n && self.angles.is_for(n)
    }

    /// What the force kernel's packing pass needs from the list: the
    /// reference angles (read and updated: Δθ = θ − θ_ref, then θ_ref ← θ)
    /// and the fractional positions at the last build (for the displacement
    /// test).
    pub(crate) fn packing_references(&mut self) -> (&mut [Real], &[Vector]) {
        (self.angles.as_mut_slice(), &self.ref_frac)
    }

    /// The pairs, for the force kernel (which updates their history).
    pub(crate) fn pairs_mut(&mut self) -> &mut PairList {
        &mut self.pairs
    }

    /// Wraps every disk into the cell and rebuilds the list, carrying the
    /// history of touching pairs over to the new pairs.
    pub fn rebuild(&mut self, cell: &Cell, particles: &mut Particles) -> Result<(), CoreError> {
        let n = particles.len();
        if n > MAX_DISKS {
            return Err(CoreError::TooManyDisks {
                count: n,
                max: MAX_DISKS,
            });
        }
        // Indices of the history must be those of these disks (a list
        // restored or built for another particle set is an error, not an
        // out-of-bounds index).
        if let Some((index, i, j)) = self.pairs.first_beyond(n) {
            return Err(CoreError::InvalidHistory {
                index,
                i,
                j,
                reason: format!("disk index out of range for {n} disks"),
            });
        }
        let rmax = particles.max_radius();
        let min_width = cell.widths().min_element();
        // Written so that a NaN width (which a degenerate cell gave before
        // dem-box rejected it) fails the test too.
        let needed = 2.0 * rmax + self.skin;
        if n > 0 && (min_width.is_nan() || min_width <= needed) {
            return Err(CoreError::CellTooSmall {
                width: min_width,
                needed,
            });
        }
        // History by image-invariant key, before wrapping changes the labels.
        let carried = CarriedHistory::new(self.pairs.history(particles.images()).collect());
        wrap_all(cell, particles)?;
        let cutoff = 2.0 * rmax + self.skin;
        let found = find_pairs(cell, particles.positions(), cutoff);
        if let Some((i, j)) = found.coincident {
            return Err(CoreError::CoincidentDisks { i, j });
        }
        self.cutoff = cutoff;
        self.pairs = PairList::build(
            found.pairs,
            n,
            particles.images(),
            particles.mass(),
            carried,
            cell,
        );
        self.ref_frac = particles
            .positions()
            .iter()
            .map(|r| cell.to_fractional(*r))
            .collect();
        self.ref_cell = Some(cell.clone());
        if !self.angles.is_for(n) {
            self.angles.set(particles.angles());
        }
        self.force_rebuild = false;
        self.builds += 1;
        Ok(())
    }
}

/// Whether a disk at `r`, at fractional position `s0` at the last build,
/// moved by |r − h s0|² ≥ `limit` (the rebuild test of one disk).
#[inline(always)]
pub(crate) fn moved_beyond(r: Vector, s0: Vector, h: DMat2, limit: Real) -> bool {
    (r - h * s0).length_squared() >= limit
}

/// Largest number of cell lengths a disk may lie outside the cell when it
/// is wrapped (2^20): beyond that a position is absurd (and its wrap count
/// would saturate), and the rebuild says so.
pub(crate) const MAX_WRAP: i32 = 1 << 20;

/// Wraps every disk into the cell and adds the wraps to its image counter.
/// A disk more than [`MAX_WRAP`] cell lengths away, or whose counter would
/// overflow, is an error (and nothing is changed).
fn wrap_all(cell: &Cell, particles: &mut Particles) -> Result<(), CoreError> {
    let wrapped: Vec<(Vector, Image)> = particles
        .positions()
        .iter()
        .map(|r| cell.wrap(*r))
        .collect();
    let mut images = particles.images().to_vec();
    for (index, (n, (_, m))) in images.iter_mut().zip(&wrapped).enumerate() {
        let r = particles.positions()[index];
        if m.x.unsigned_abs() > MAX_WRAP.unsigned_abs()
            || m.y.unsigned_abs() > MAX_WRAP.unsigned_abs()
        {
            return Err(CoreError::InvalidParticle {
                index,
                field: "position",
                value: if m.x.unsigned_abs() > MAX_WRAP.unsigned_abs() {
                    r.x
                } else {
                    r.y
                },
                reason: "more than 2^20 cell lengths outside the cell",
            });
        }
        match (n.x.checked_add(m.x), n.y.checked_add(m.y)) {
            (Some(x), Some(y)) => *n = Image::new(x, y),
            _ => {
                return Err(CoreError::InvalidParticle {
                    index,
                    field: "image",
                    value: f64::from(if n.x.checked_add(m.x).is_none() {
                        n.x
                    } else {
                        n.y
                    }),
                    reason: "the periodic image counter would overflow",
                });
            }
        }
    }
    for (r, (w, _)) in particles.positions_mut().iter_mut().zip(&wrapped) {
        *r = *w;
    }
    particles.images_mut().copy_from_slice(&images);
    Ok(())
}
