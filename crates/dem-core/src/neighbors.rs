//! Verlet neighbour list with skin, built by binning in fractional
//! coordinates, that also carries the tangential contact history.
//!
//! A pair (i < j, k) stands for disk i and the image r_j + h k of disk j:
//! r_ij = r_i − r_j − h k. The list holds every pair closer than the cut-off
//! r_c = 2 R_max + skin. Bins are laid out in fractional coordinates with at
//! least r_c of perpendicular width each (w₁/n₁ ≥ r_c, w₂/n₂ ≥ r_c), which is
//! correct for any tilt; with fewer than three bins along an axis the list
//! falls back to an all-pairs search over a block of images. The grid has
//! at most about four bins per disk (wider bins in a huge dilute cell,
//! which find the same pairs). The binned
//! search visits each pair of neighbouring bins once (a bin with itself and
//! four of its eight neighbours) and then orders the pairs by a counting
//! sort on i; visiting the full stencil and keeping j > i did every
//! distance test twice (a rebuild of 20 000 disks 4.7 → 3.5–3.8 ms on one
//! thread).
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
//! ## History
//! Each pair stores the signed spring ξ and the unit normal at the last
//! evaluation. History is keyed by (i, j, K) with the image-invariant label
//! K = k + n_i − n_j (n = the disks' wrap counters), so it survives rebuilds,
//! wraps and Lees–Edwards flips; it is created (ξ = 0) at first overlap and
//! deleted when the overlap ends.
//!
//! ## Pair order
//! For the deterministic parallel force evaluation the disks are cut into
//! fixed blocks of `BLOCK` consecutive indices, and the list orders its pairs
//! as [pairs inside block 0][pairs inside block 1]…[pairs across blocks],
//! each group sorted by (i, j, k). A pair is internal when both disks are in
//! the block and k = 0, so internal pairs need no lattice vector.
//!
//! ## Storage
//! The force kernel streams the pairs every evaluation, so their hot part
//! is a 32-byte record ([`ListPair`]: i, j with a touching bit, the normal
//! and ξ; two per cache line), and what the kernel does not need per pair
//! lives beside it: the image labels (read at rebuilds) and the cached
//! lattice vectors h k of the cross pairs only. Halving the record from
//! 64 bytes made a damped step on 20 000 disks 8 % faster on one and on two
//! threads (paired runs).

use dem_box::{Cell, FlipEvent};
use glam::DMat2;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::contact_law::effective_mass;
use crate::forces::{BLOCK, Body, PairResult};
use crate::math::{Image, Real, Vector};
use crate::{CoreError, Particles};

/// Bit marking, in a gather entry, that the particle is the pair's `j`.
const ROLE_J: u32 = 1 << 31;

/// Bit marking, in [`ListPair`]'s second index, a touching pair.
const TOUCHING: u32 = 1 << 31;

/// The largest number of disks a list indexes (indices below [`TOUCHING`]).
const MAX_DISKS: usize = TOUCHING as usize;

/// One pair as the force kernel streams it: the disks, whether they touched
/// at the last evaluation, and the history (32 bytes, aligned so that two
/// share a cache line).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[repr(C, align(32))]
pub(crate) struct ListPair {
    /// First disk (i < j).
    pub(crate) i: u32,
    /// Second disk, with [`TOUCHING`] set for a touching pair.
    j_touching: u32,
    /// Unit normal at the last force evaluation (touching pairs only).
    pub(crate) n_prev: Vector,
    /// Signed tangential spring ξ (zero unless touching).
    pub(crate) xi: Real,
}

impl ListPair {
    /// A pair without contact history.
    fn new(i: u32, j: u32) -> ListPair {
        ListPair {
            i,
            j_touching: j,
            n_prev: Vector::ZERO,
            xi: 0.0,
        }
    }

    /// A touching pair carrying the history (normal, ξ) of an earlier
    /// evaluation.
    fn with_history(i: u32, j: u32, n_prev: Vector, xi: Real) -> ListPair {
        ListPair {
            i,
            j_touching: j | TOUCHING,
            n_prev,
            xi,
        }
    }

    /// The second disk.
    #[inline(always)]
    pub(crate) fn j(&self) -> u32 {
        self.j_touching & !TOUCHING
    }

    /// Whether the disks overlapped at the last evaluation.
    #[inline(always)]
    pub(crate) fn touching(&self) -> bool {
        self.j_touching & TOUCHING != 0
    }

    /// Marks the pair touching.
    #[inline(always)]
    pub(crate) fn set_touching(&mut self) {
        self.j_touching |= TOUCHING;
    }

    /// The record as a row of four lanes (i | j with the touching bit, n_x,
    /// n_y, ξ); the touching bit is then the sign bit of the first lane.
    #[inline(always)]
    pub(crate) fn as_lanes(&self) -> [Real; 4] {
        const {
            assert!(
                TOUCHING == 1 << 31,
                "the touching bit must land on the sign bit"
            )
        };
        let ij = (self.i as u64) | ((self.j_touching as u64) << 32);
        [Real::from_bits(ij), self.n_prev.x, self.n_prev.y, self.xi]
    }

    /// Marks the pair not touching and resets its spring (ξ = 0).
    #[inline(always)]
    pub(crate) fn clear(&mut self) {
        self.j_touching &= !TOUCHING;
        self.xi = 0.0;
    }
}

/// One pair of the list with its contact history, as [`NeighborList::pairs`]
/// hands it out (assembled from the list's arrays).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairSlot {
    /// First disk (i < j).
    pub i: u32,
    /// Second disk.
    pub j: u32,
    /// Image label k of j: r_ij = r_i − r_j − h k.
    pub image: Image,
    /// Lattice vector h k (cached for the current cell).
    pub offset: Vector,
    /// Unit normal at the last force evaluation (touching pairs only).
    pub n_prev: Vector,
    /// Signed tangential spring ξ (zero unless touching).
    pub xi: Real,
    /// Whether the disks overlapped at the last evaluation.
    pub touching: bool,
}

/// The history of one touching contact, keyed independently of the list.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactHistory {
    /// First disk (i < j).
    pub i: u32,
    /// Second disk.
    pub j: u32,
    /// Image-invariant label K = k + n_i − n_j.
    pub key_image: Image,
    /// Signed tangential spring ξ.
    pub xi: Real,
    /// Unit normal at the last evaluation.
    pub n_prev: Vector,
}

impl ContactHistory {
    /// Checks a stored history against the disks it belongs to: for every
    /// entry i < j < `particles.len()`, ξ finite, n_prev finite with
    /// | |n_prev|² − 1 | ≤ 1e-6, |K| ≤ [`Particles::MAX_IMAGE`] per
    /// component, and no (i, j, K) twice. The first violation is a
    /// [`CoreError::InvalidHistory`] naming the entry.
    ///
    /// ```
    /// use dem_core::{ContactHistory, CoreError, Image, Particles, Vector};
    /// let p = Particles::new(vec![Vector::ZERO, Vector::X], vec![1.0, 1.0]).unwrap();
    /// let h = ContactHistory { i: 0, j: 1, key_image: Image::ZERO, xi: 0.1, n_prev: Vector::X };
    /// assert!(ContactHistory::validate(&[h], &p).is_ok());
    /// let bad = ContactHistory { j: 7, ..h };
    /// assert!(matches!(
    ///     ContactHistory::validate(&[h, bad], &p),
    ///     Err(CoreError::InvalidHistory { index: 1, .. })
    /// ));
    /// ```
    pub fn validate(history: &[ContactHistory], particles: &Particles) -> Result<(), CoreError> {
        let n = particles.len();
        let bad = |index: usize, h: &ContactHistory, reason: String| CoreError::InvalidHistory {
            index,
            i: h.i,
            j: h.j,
            reason,
        };
        for (index, h) in history.iter().enumerate() {
            if h.i >= h.j {
                return Err(bad(index, h, "needs i < j".into()));
            }
            if h.j as usize >= n {
                return Err(bad(
                    index,
                    h,
                    format!("disk index out of range for {n} disks"),
                ));
            }
            let k = h.key_image;
            if k.x.unsigned_abs() > Particles::MAX_IMAGE.unsigned_abs()
                || k.y.unsigned_abs() > Particles::MAX_IMAGE.unsigned_abs()
            {
                return Err(bad(
                    index,
                    h,
                    format!("image label ({}, {}) is beyond ±2^28", k.x, k.y),
                ));
            }
            if !h.xi.is_finite() {
                return Err(bad(index, h, format!("spring xi = {} is not finite", h.xi)));
            }
            let norm2 = h.n_prev.length_squared();
            if !(h.n_prev.is_finite() && (norm2 - 1.0).abs() <= 1e-6) {
                return Err(bad(
                    index,
                    h,
                    format!(
                        "normal ({}, {}) is not a unit vector",
                        h.n_prev.x, h.n_prev.y
                    ),
                ));
            }
        }
        let mut keys: Vec<(u32, u32, i32, i32, usize)> = history
            .iter()
            .enumerate()
            .map(|(index, h)| (h.i, h.j, h.key_image.x, h.key_image.y, index))
            .collect();
        keys.sort_unstable();
        for w in keys.windows(2) {
            if (w[0].0, w[0].1, w[0].2, w[0].3) == (w[1].0, w[1].1, w[1].2, w[1].3) {
                let index = w[0].4.max(w[1].4);
                return Err(bad(
                    index,
                    &history[index],
                    format!("the same contact as entry {}", w[0].4.min(w[1].4)),
                ));
            }
        }
        Ok(())
    }
}

/// Block structure of the pair list (see the module docs).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub(crate) struct Layout {
    /// Start of the internal pairs of every block; the last entry is the
    /// start of the cross pairs.
    pub(crate) block_starts: Vec<u32>,
    /// Cross gather entries, sorted by (disk, cross-pair index): the disk
    /// and the cross-pair index with [`ROLE_J`].
    pub(crate) gather_particle: Vec<u32>,
    pub(crate) gather_entry: Vec<u32>,
    /// Range of the gather entries of every block's disks.
    pub(crate) gather_block: Vec<u32>,
}

/// Verlet list with skin and the contact history it carries.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct NeighborList {
    skin: Real,
    cutoff: Real,
    pub(crate) pairs: Vec<ListPair>,
    /// Image label k of every pair, in list order.
    images: Vec<Image>,
    /// Cached lattice vector h k of every cross pair, in cross-pair order
    /// (internal pairs have k = 0).
    pub(crate) cross_offsets: Vec<Vector>,
    pub(crate) layout: Layout,
    /// Effective mass m_i m_j/(m_i + m_j) of every pair, in list order.
    pub(crate) pair_meff: Vec<Real>,
    /// Per cross pair results of the last evaluation (scratch).
    #[serde(skip)]
    pub(crate) cross_results: Vec<PairResult>,
    /// Packed disks of the current evaluation (scratch).
    #[serde(skip)]
    pub(crate) bodies: Vec<Body>,
    ref_frac: Vec<Vector>,
    ref_cell: Option<Cell>,
    /// θ of every disk at the last evaluation, for the spring increments.
    pub(crate) theta_ref: Vec<Real>,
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
            pairs: Vec::new(),
            images: Vec::new(),
            cross_offsets: Vec::new(),
            layout: Layout {
                block_starts: vec![0],
                ..Layout::default()
            },
            pair_meff: Vec::new(),
            cross_results: Vec::new(),
            bodies: Vec::new(),
            ref_frac: Vec::new(),
            ref_cell: None,
            theta_ref: Vec::new(),
            force_rebuild: true,
            builds: 0,
        })
    }

    /// The skin.
    pub fn skin(&self) -> Real {
        self.skin
    }

    /// The list cut-off r_c = 2 R_max + skin of the last build.
    pub fn cutoff(&self) -> Real {
        self.cutoff
    }

    /// Pairs of the list, with their history, in the block order of the
    /// module docs.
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
    pub fn pairs(&self) -> impl ExactSizeIterator<Item = PairSlot> + '_ {
        let cross_start = self.cross_start();
        self.pairs
            .iter()
            .zip(&self.images)
            .enumerate()
            .map(move |(k, (p, &image))| PairSlot {
                i: p.i,
                j: p.j(),
                image,
                offset: k
                    .checked_sub(cross_start)
                    .and_then(|c| self.cross_offsets.get(c))
                    .copied()
                    .unwrap_or(Vector::ZERO),
                n_prev: p.n_prev,
                xi: p.xi,
                touching: p.touching(),
            })
    }

    /// Index of the first cross pair.
    fn cross_start(&self) -> usize {
        self.layout.block_starts.last().map_or(0, |&s| s as usize)
    }

    /// How many times the list was built.
    pub fn builds(&self) -> u64 {
        self.builds
    }

    /// Number of touching pairs at the last evaluation.
    pub fn touching(&self) -> usize {
        self.pairs.iter().filter(|p| p.touching()).count()
    }

    /// The history of every touching contact, in list order.
    pub fn history(&self, particles: &Particles) -> Vec<ContactHistory> {
        self.touching_keys(particles)
            .map(|(p, key_image)| ContactHistory {
                i: p.i,
                j: p.j(),
                key_image,
                xi: p.xi,
                n_prev: p.n_prev,
            })
            .collect()
    }

    /// The touching pairs with their image-invariant labels K = k + n_i − n_j.
    fn touching_keys<'a>(
        &'a self,
        particles: &'a Particles,
    ) -> impl Iterator<Item = (&'a ListPair, Image)> + 'a {
        let images = particles.images();
        self.pairs
            .iter()
            .zip(&self.images)
            .filter(|(p, _)| p.touching())
            .map(|(p, &k)| (p, k + images[p.i as usize] - images[p.j() as usize]))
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
        let images = particles.images();
        self.images = history
            .iter()
            .map(|h| h.key_image - images[h.i as usize] + images[h.j as usize])
            .collect();
        self.pairs = history
            .iter()
            .map(|h| ListPair::with_history(h.i, h.j, h.n_prev, h.xi))
            .collect();
        // Only the rebuild this forces gives the pairs lattice vectors and
        // blocks: until then they are all cross pairs at h k = 0.
        self.layout = Layout {
            block_starts: vec![0],
            ..Layout::default()
        };
        self.cross_offsets = vec![Vector::ZERO; self.pairs.len()];
        self.force_rebuild = true;
        Ok(())
    }

    /// Computes the cached lattice vectors h k of the cross pairs for `cell`
    /// (at a build and after the cell changed).
    pub(crate) fn refresh_offsets(&mut self, cell: &Cell) {
        let cross = &self.images[self.cross_start()..];
        self.cross_offsets.clear();
        self.cross_offsets
            .extend(cross.iter().map(|&k| cell.lattice_vector(k)));
    }

    /// Points every touching pair's stored normal along its current branch
    /// vector r_i − r_j − h k, so that the displacement since the last
    /// evaluation does not enter the next spring increment (the offsets must
    /// be current: call after [`NeighborList::refresh_offsets`]).
    pub(crate) fn rereference_normals(&mut self, positions: &[Vector]) {
        let cross_start = self.cross_start();
        for (k, p) in self.pairs.iter_mut().enumerate() {
            if !p.touching() {
                continue;
            }
            let offset = k
                .checked_sub(cross_start)
                .and_then(|c| self.cross_offsets.get(c))
                .copied()
                .unwrap_or(Vector::ZERO);
            // The force kernel's arithmetic for the normal, so that the next
            // evaluation sees a turn of exactly zero.
            let r = positions[p.i as usize] - positions[p.j() as usize] - offset;
            let d = r.length_squared().sqrt();
            if d > 0.0 {
                p.n_prev = r * (1.0 / d);
            }
        }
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
        let pairs: Option<Vec<Image>> = self.images.iter().map(|&k| transform(k)).collect();
        let disks: Option<Vec<Image>> = particles.images().iter().map(|&k| transform(k)).collect();
        let (Some(pairs), Some(disks)) = (pairs, disks) else {
            return Err(CoreError::InvalidParameter {
                name: "flip shift",
                value: f64::from(flip.shift),
                reason: "relabelling the periodic images would overflow",
            });
        };
        self.images = pairs;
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
        let moved = if crate::forces::serial(pos.len()) {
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

    /// Whether the list holds its per-disk references for `n` disks.
    pub(crate) fn is_initialised(&self, n: usize) -> bool {
        self.ref_frac.len() == n && self.theta_ref.len() == n
    }

    /// The buffers of the packing pass: packed disks, θ at the last
    /// evaluation (both written) and fractional positions at the last build.
    pub(crate) fn pack_buffers(&mut self) -> (&mut Vec<Body>, &mut [Real], &[Vector]) {
        (&mut self.bodies, &mut self.theta_ref, &self.ref_frac)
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
        if let Some((index, p)) = self
            .pairs
            .iter()
            .enumerate()
            .find(|(_, p)| p.j() as usize >= n)
        {
            return Err(CoreError::InvalidHistory {
                index,
                i: p.i,
                j: p.j(),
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
        // History by image-invariant key, before wrapping changes the labels,
        // sorted by key (the list is made of sorted runs, which the stable
        // sort merges in linear time).
        let mut old: Vec<OldContact> = self
            .touching_keys(particles)
            .map(|(p, key_image)| OldContact {
                key: (p.i, p.j(), key_image),
                xi: p.xi,
                n_prev: p.n_prev,
            })
            .collect();
        old.sort_by(|a, b| key_cmp(&a.key, &b.key));
        wrap_all(cell, particles)?;
        let cutoff = 2.0 * rmax + self.skin;
        let found = find_pairs(cell, particles.positions(), cutoff);
        if let Some((i, j)) = found.coincident {
            return Err(CoreError::CoincidentDisks { i, j });
        }
        self.cutoff = cutoff;
        let found = found.pairs;
        let images = particles.images();
        // Attach the history by a sorted merge (new pairs are sorted by
        // (i, j, k), hence by key) and split internal from cross pairs.
        let nblocks = n.div_ceil(BLOCK);
        let mut block_starts = vec![0u32; nblocks + 1];
        let mut pairs = Vec::with_capacity(found.len());
        let mut pair_images = Vec::with_capacity(found.len());
        let (mut cross, mut cross_images) = (Vec::new(), Vec::new());
        let mut o = 0;
        for f in found {
            let key = (
                f.i,
                f.j,
                f.image + images[f.i as usize] - images[f.j as usize],
            );
            while o < old.len() && key_cmp(&old[o].key, &key).is_lt() {
                o += 1;
            }
            let p = if o < old.len() && old[o].key == key {
                let h = &old[o];
                o += 1;
                ListPair::with_history(f.i, f.j, h.n_prev, h.xi)
            } else {
                ListPair::new(f.i, f.j)
            };
            let b = f.i as usize / BLOCK;
            if b == f.j as usize / BLOCK && f.image == Image::ZERO {
                block_starts[b + 1] += 1;
                pairs.push(p);
                pair_images.push(f.image);
            } else {
                cross.push(p);
                cross_images.push(f.image);
            }
        }
        for b in 0..nblocks {
            block_starts[b + 1] += block_starts[b];
        }
        self.layout = build_layout(n, block_starts, &cross);
        pairs.append(&mut cross);
        pair_images.append(&mut cross_images);
        let mass = particles.mass();
        self.pair_meff = pairs
            .iter()
            .map(|p| effective_mass(mass[p.i as usize], mass[p.j() as usize]))
            .collect();
        self.pairs = pairs;
        self.images = pair_images;
        self.refresh_offsets(cell);
        self.cross_results.clear();
        self.ref_frac = particles
            .positions()
            .iter()
            .map(|r| cell.to_fractional(*r))
            .collect();
        self.ref_cell = Some(cell.clone());
        if self.theta_ref.len() != n {
            self.theta_ref = particles.angles().to_vec();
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

/// Decodes a gather entry into (pair index, whether the particle is `j`).
#[inline]
pub(crate) fn decode_gather(entry: u32) -> (usize, bool) {
    ((entry & !ROLE_J) as usize, entry & ROLE_J != 0)
}

/// History of a touching pair, keyed by (i, j, K).
struct OldContact {
    key: (u32, u32, Image),
    xi: Real,
    n_prev: Vector,
}

fn key_cmp(a: &(u32, u32, Image), b: &(u32, u32, Image)) -> std::cmp::Ordering {
    (a.0, a.1, a.2.x, a.2.y).cmp(&(b.0, b.1, b.2.x, b.2.y))
}

/// The gather lists of the cross pairs `cross`.
fn build_layout(n: usize, block_starts: Vec<u32>, cross: &[ListPair]) -> Layout {
    let nblocks = n.div_ceil(BLOCK);
    let mut entries: Vec<(u32, u32)> = Vec::with_capacity(2 * cross.len());
    for (k, p) in cross.iter().enumerate() {
        entries.push((p.i, k as u32));
        entries.push((p.j(), k as u32 | ROLE_J));
    }
    entries.sort_unstable_by_key(|&(a, e)| (a, e & !ROLE_J));
    let mut gather_block = vec![0u32; nblocks + 1];
    for &(a, _) in &entries {
        gather_block[a as usize / BLOCK + 1] += 1;
    }
    for b in 0..nblocks {
        gather_block[b + 1] += gather_block[b];
    }
    Layout {
        block_starts,
        gather_particle: entries.iter().map(|e| e.0).collect(),
        gather_entry: entries.iter().map(|e| e.1).collect(),
        gather_block,
    }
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

/// A pair (i < j, k) found by the search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FoundPair {
    pub(crate) i: u32,
    pub(crate) j: u32,
    pub(crate) image: Image,
}

impl FoundPair {
    /// The pair of disks a and c ≠ a at separation r_a − r_c − h k, stored
    /// with i < j (as (c, a, −k) if c < a).
    #[inline]
    fn new(a: u32, c: u32, k: Image) -> FoundPair {
        if a < c {
            FoundPair {
                i: a,
                j: c,
                image: k,
            }
        } else {
            FoundPair {
                i: c,
                j: a,
                image: -k,
            }
        }
    }
}

/// Bin `b + d` on a periodic axis of `n` bins and the image shift (−1, 0, 1)
/// of reaching it across the boundary.
#[inline]
fn wrap_bin(b: usize, d: i32, n: usize) -> (usize, i32) {
    if d < 0 && b == 0 {
        (n - 1, -1)
    } else if d > 0 && b + 1 == n {
        (0, 1)
    } else {
        ((b as isize + d as isize) as usize, 0)
    }
}

/// What a pair search found: the pairs, and the first (smallest (i, j))
/// pair of disks at exactly zero distance, which has no contact normal.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Found {
    /// All pairs (i < j, k) within the cut-off, sorted by (i, j, k).
    pub(crate) pairs: Vec<FoundPair>,
    /// The smallest (i, j) at zero distance, if any.
    pub(crate) coincident: Option<(u32, u32)>,
}

/// The pairs one task of the binned search found, and its first pair at
/// zero distance.
type TaskPairs = (Vec<FoundPair>, Option<(u32, u32)>);

/// The smaller of two optional (i, j) pairs.
fn first_of(a: Option<(u32, u32)>, b: Option<(u32, u32)>) -> Option<(u32, u32)> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, None) => a,
        (None, b) => b,
    }
}

/// Bins per axis for `n` disks in a cell of perpendicular widths `w`: as
/// many bins at least `cutoff` wide as fit, but at most about four per disk
/// (and at least 3 × 3), so that a huge dilute cell (1e15 wide with unit
/// disks) neither overflows the bin count nor allocates ~(w/r_c)² bins.
/// Wider bins find the same pairs; a dense packing has fewer bins than
/// disks, so the cap never binds there. Fewer than 3 along an axis means
/// the cell is too narrow for bins.
fn bin_counts(w: Vector, cutoff: Real, n: usize) -> [usize; 2] {
    let (fx, fy) = ((w.x / cutoff).floor(), (w.y / cutoff).floor());
    let cap = (4.0 * n as Real).max(9.0);
    if fx >= 3.0 && fy >= 3.0 && fx * fy > cap {
        let shrink = (cap / (fx * fy)).sqrt();
        let bx = (fx * shrink)
            .floor()
            .clamp(3.0, fx.min((cap / 3.0).floor()));
        let by = (cap / bx).floor().clamp(3.0, fy);
        return [bx as usize, by as usize];
    }
    [fx as usize, fy as usize]
}

/// All pairs (i < j, k) with |r_i − r_j − h k| < cutoff, sorted by (i, j, k),
/// and the first pair at zero distance. Positions must be wrapped into the
/// cell.
pub(crate) fn find_pairs(cell: &Cell, pos: &[Vector], cutoff: Real) -> Found {
    let nb = bin_counts(cell.widths(), cutoff, pos.len());
    if nb[0] < 3 || nb[1] < 3 || cutoff >= cell.rounding_range() {
        return find_pairs_all_images(cell, pos, cutoff);
    }
    let n = pos.len();
    let bin_of = |r: Vector| {
        let s = cell.to_fractional(r);
        let bx = ((s.x * nb[0] as Real) as usize).min(nb[0] - 1);
        let by = ((s.y * nb[1] as Real) as usize).min(nb[1] - 1);
        (bx, by)
    };
    // Counting sort of disks into bins, keeping index order inside a bin.
    let nbins = nb[0] * nb[1];
    let bins: Vec<(usize, usize)> = pos.iter().map(|r| bin_of(*r)).collect();
    let mut start = vec![0usize; nbins + 1];
    for &(bx, by) in &bins {
        start[by * nb[0] + bx + 1] += 1;
    }
    for b in 0..nbins {
        start[b + 1] += start[b];
    }
    let mut fill = start.clone();
    let mut members = vec![0u32; n];
    for (i, &(bx, by)) in bins.iter().enumerate() {
        let b = by * nb[0] + bx;
        members[fill[b]] = i as u32;
        fill[b] += 1;
    }
    let cut2 = cutoff * cutoff;
    // Half stencil: a bin's own later members and four of its eight
    // neighbours, so that every pair of bins is visited once (with at least
    // three bins per axis no two offsets reach the same pair of bins through
    // the same image, and a bin is never its own neighbour). The
    // image of a neighbour follows from the bin offset: a bin reached across
    // the boundary holds the images shifted by one lattice vector, and the
    // image within the cut-off is unique.
    const HALF: [(i32, i32); 4] = [(1, 0), (-1, 1), (0, 1), (1, 1)];
    let rows_per_task = 4;
    let found: Vec<TaskPairs> = (0..nb[1].div_ceil(rows_per_task))
        .into_par_iter()
        .map(|t| {
            let mut out = Vec::new();
            let mut coincident = None;
            for by in t * rows_per_task..((t + 1) * rows_per_task).min(nb[1]) {
                for bx in 0..nb[0] {
                    let b = by * nb[0] + bx;
                    let own = &members[start[b]..start[b + 1]];
                    let neighbours = HALF.map(|(dx, dy)| {
                        let (xb, kx) = wrap_bin(bx, dx, nb[0]);
                        let (yb, ky) = wrap_bin(by, dy, nb[1]);
                        let k = Image::new(kx, ky);
                        let c = yb * nb[0] + xb;
                        (&members[start[c]..start[c + 1]], cell.lattice_vector(k), k)
                    });
                    for (p, &a) in own.iter().enumerate() {
                        let ra = pos[a as usize];
                        // Members are in index order, so a < c here.
                        for &c in &own[p + 1..] {
                            let d2 = (ra - pos[c as usize]).length_squared();
                            if d2 < cut2 {
                                let f = FoundPair::new(a, c, Image::ZERO);
                                if d2 == 0.0 {
                                    coincident = first_of(coincident, Some((f.i, f.j)));
                                }
                                out.push(f);
                            }
                        }
                        for (others, offset, k) in &neighbours {
                            for &c in *others {
                                let d2 = (ra - pos[c as usize] - *offset).length_squared();
                                if d2 < cut2 {
                                    let f = FoundPair::new(a, c, *k);
                                    if d2 == 0.0 {
                                        coincident = first_of(coincident, Some((f.i, f.j)));
                                    }
                                    out.push(f);
                                }
                            }
                        }
                    }
                }
            }
            (out, coincident)
        })
        .collect();
    let coincident = found.iter().fold(None, |c, (_, d)| first_of(c, *d));
    let found = found.into_iter().map(|(f, _)| f).collect();
    Found {
        pairs: sorted_by_pair(n, found),
        coincident,
    }
}

/// The pairs of `found` sorted by (i, j, k): a counting sort by i, then each
/// disk's few pairs by (j, k).
fn sorted_by_pair(n: usize, found: Vec<Vec<FoundPair>>) -> Vec<FoundPair> {
    let mut start = vec![0usize; n + 1];
    for p in found.iter().flatten() {
        start[p.i as usize + 1] += 1;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut out = vec![FoundPair::new(0, 1, Image::ZERO); start[n]];
    let mut fill = start.clone();
    for p in found.into_iter().flatten() {
        out[fill[p.i as usize]] = p;
        fill[p.i as usize] += 1;
    }
    for i in 0..n {
        out[start[i]..start[i + 1]].sort_unstable_by_key(|p| (p.j, p.image.x, p.image.y));
    }
    out
}

/// All-pairs search over a block of images, for cells too small for bins.
fn find_pairs_all_images(cell: &Cell, pos: &[Vector], cutoff: Real) -> Found {
    let w = cell.widths().min_element();
    let m = (cutoff / w).ceil() as i32 + 1;
    let cut2 = cutoff * cutoff;
    let mut out = Vec::new();
    let mut coincident = None;
    for i in 0..pos.len() {
        for j in i + 1..pos.len() {
            let d = pos[i] - pos[j];
            let base = cell.image_by_rounding(d).1;
            for kx in -m..=m {
                for ky in -m..=m {
                    let k = base + Image::new(kx, ky);
                    let d2 = (d - cell.lattice_vector(k)).length_squared();
                    if d2 < cut2 {
                        if d2 == 0.0 {
                            coincident = first_of(coincident, Some((i as u32, j as u32)));
                        }
                        out.push(FoundPair {
                            i: i as u32,
                            j: j as u32,
                            image: k,
                        });
                    }
                }
            }
        }
    }
    out.sort_unstable_by_key(|p| (p.i, p.j, p.image.x, p.image.y));
    Found {
        pairs: out,
        coincident,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The binned search finds exactly the pairs of the search over all
        /// images, in the same (i, j, k) order, in rectangular, sheared and
        /// tilted cells, with disks on and across the boundaries.
        #[test]
        fn binned_search_equals_all_images(
            lx in 7.5..30.0f64,
            aspect in 0.4..2.5f64,
            tilt_frac in -0.5..0.5f64,
            cutoff in 1.0..2.6f64,
            frac in prop::collection::vec((0.0..1.0f64, 0.0..1.0f64), 2..160),
        ) {
            let cell = Cell::new(lx, lx * aspect, tilt_frac * lx).unwrap();
            // Disks on the edges too (a fractional coordinate 0), wrapped as
            // the list keeps them.
            let pos: Vec<Vector> = frac
                .iter()
                .enumerate()
                .map(|(k, &(x, y))| {
                    let s = match k % 7 {
                        0 => Vector::new(0.0, y),
                        1 => Vector::new(x, 0.0),
                        _ => Vector::new(x, y),
                    };
                    cell.wrap(cell.to_cartesian(s)).0
                })
                .collect();
            // Only cells that the binned search handles (otherwise both
            // sides would be the all-images search).
            let w = cell.widths();
            prop_assume!(w.min_element() >= 3.0 * cutoff && cutoff < cell.rounding_range());
            prop_assert_eq!(find_pairs(&cell, &pos, cutoff), find_pairs_all_images(&cell, &pos, cutoff));
        }

        /// The grid never exceeds about four bins per disk (at least 3 × 3),
        /// its bins are never narrower than the cut-off, and it is left
        /// alone when it is small enough: a 1e15 cell with two disks used to
        /// ask for ~1e29 bins (an overflow).
        #[test]
        fn bin_counts_are_bounded_by_the_disks(
            log_wx in 0.0..15.0f64,
            log_wy in 0.0..15.0f64,
            cutoff in 0.5..3.0f64,
            n in 0usize..5000,
        ) {
            let w = Vector::new(10f64.powf(log_wx), 10f64.powf(log_wy));
            let nb = bin_counts(w, cutoff, n);
            let full = [(w.x / cutoff).floor(), (w.y / cutoff).floor()];
            let cap = (4 * n).max(9);
            if full[0] >= 3.0 && full[1] >= 3.0 {
                prop_assert!(nb[0] >= 3 && nb[1] >= 3, "{nb:?}");
                prop_assert!(nb[0] * nb[1] <= cap, "{nb:?} for {n} disks");
                prop_assert!(w.x / nb[0] as f64 >= cutoff && w.y / nb[1] as f64 >= cutoff);
                if full[0] * full[1] <= cap as f64 {
                    prop_assert_eq!(nb, [full[0] as usize, full[1] as usize]);
                }
            } else {
                prop_assert!(nb[0] < 3 || nb[1] < 3);
            }
        }

        /// The smallest binned case, three bins along each axis (each bin's
        /// neighbours across both edges are then the same two bins).
        #[test]
        fn three_bins_per_axis(frac in prop::collection::vec((0.0..1.0f64, 0.0..1.0f64), 2..120), tilt in -0.5..0.5f64) {
            let cutoff = 2.0;
            let cell = Cell::new(6.2, 6.4, tilt * 6.2).unwrap();
            let w = cell.widths();
            prop_assume!((w.x / cutoff).floor() == 3.0 && (w.y / cutoff).floor() == 3.0);
            let pos: Vec<Vector> = frac.iter().map(|&(x, y)| cell.to_cartesian(Vector::new(x, y))).collect();
            prop_assert_eq!(find_pairs(&cell, &pos, cutoff), find_pairs_all_images(&cell, &pos, cutoff));
        }
    }
}
