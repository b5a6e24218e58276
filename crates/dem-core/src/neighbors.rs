//! Verlet neighbour list with skin, built by binning in fractional
//! coordinates, that also carries the tangential contact history.
//!
//! A pair (i < j, k) stands for disk i and the image r_j + h k of disk j:
//! r_ij = r_i − r_j − h k. The list holds every pair closer than the cut-off
//! r_c = 2 R_max + skin. Bins are laid out in fractional coordinates with at
//! least r_c of perpendicular width each (w₁/n₁ ≥ r_c, w₂/n₂ ≥ r_c), which is
//! correct for any tilt; with fewer than three bins along an axis the list
//! falls back to an all-pairs search over a block of images.
//!
//! ## Rebuild criterion
//! With s⁰ and h⁰ the fractional positions and cell at the last build, the
//! change of any pair vector is bounded by
//! |Δr_ij| ≤ 2 max_i |r_i − h s⁰_i| + ‖h (h⁰)⁻¹ − I‖ r_c,
//! so the list is rebuilt when that bound reaches the skin. Affine steps
//! therefore count as displacement.
//!
//! ## History
//! Each pair slot stores the signed spring ξ and the separation at the last
//! evaluation. History is keyed by (i, j, K) with the image-invariant label
//! K = k + n_i − n_j (n = the disks' wrap counters), so it survives rebuilds,
//! wraps and Lees–Edwards flips; it is created (ξ = 0) at first overlap and
//! deleted when the overlap ends.
//!
//! ## Pair order
//! For the deterministic parallel force evaluation the disks are cut into
//! fixed blocks of `BLOCK` consecutive indices, and the list orders its pairs
//! as [pairs inside block 0][pairs inside block 1]…[pairs across blocks],
//! each group sorted by (i, j, k). The internal pairs, concatenated, are
//! therefore sorted by (i, j, k) too.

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

/// One pair of the list with its contact history.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairSlot {
    /// First disk (i < j).
    pub i: u32,
    /// Second disk.
    pub j: u32,
    /// Image label k of j: r_ij = r_i − r_j − h k.
    pub image: Image,
    /// Cached lattice vector h k.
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
    pub(crate) pairs: Vec<PairSlot>,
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
    pub fn pairs(&self) -> &[PairSlot] {
        &self.pairs
    }

    /// How many times the list was built.
    pub fn builds(&self) -> u64 {
        self.builds
    }

    /// Number of touching pairs at the last evaluation.
    pub fn touching(&self) -> usize {
        self.pairs.iter().filter(|p| p.touching).count()
    }

    /// The history of every touching contact, in list order.
    pub fn history(&self, particles: &Particles) -> Vec<ContactHistory> {
        let images = particles.images();
        self.pairs
            .iter()
            .filter(|p| p.touching)
            .map(|p| ContactHistory {
                i: p.i,
                j: p.j,
                key_image: p.image + images[p.i as usize] - images[p.j as usize],
                xi: p.xi,
                n_prev: p.n_prev,
            })
            .collect()
    }

    /// Replaces the history by `history` (e.g. from a snapshot) and forces a
    /// rebuild that attaches it to the new pairs.
    pub fn restore_history(&mut self, history: &[ContactHistory], particles: &Particles) {
        let images = particles.images();
        self.pairs = history
            .iter()
            .map(|h| {
                let image = h.key_image - images[h.i as usize] + images[h.j as usize];
                PairSlot {
                    i: h.i,
                    j: h.j,
                    image,
                    offset: Vector::ZERO,
                    n_prev: h.n_prev,
                    xi: h.xi,
                    touching: true,
                }
            })
            .collect();
        self.force_rebuild = true;
    }

    /// Recomputes the cached lattice vectors h k after the cell changed.
    pub(crate) fn refresh_offsets(&mut self, cell: &Cell) {
        let h = cell.matrix();
        for p in &mut self.pairs {
            p.offset = h * p.image.as_dvec2();
        }
    }

    /// Relabels images after a Lees–Edwards flip and schedules a rebuild.
    pub(crate) fn apply_flip(&mut self, flip: &FlipEvent, particles: &mut Particles) {
        for p in &mut self.pairs {
            p.image = flip.transform_image(p.image);
        }
        for n in particles.images_mut() {
            *n = flip.transform_image(*n);
        }
        self.force_rebuild = true;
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
        let rmax = particles.max_radius();
        let min_width = cell.widths().min_element();
        if n > 0 && min_width <= 2.0 * rmax + self.skin {
            return Err(CoreError::CellTooSmall {
                width: min_width,
                needed: 2.0 * rmax + self.skin,
            });
        }
        // History by image-invariant key, before wrapping changes the labels,
        // sorted by key (the list is made of sorted runs, which the stable
        // sort merges in linear time).
        let mut old: Vec<OldContact> = {
            let images = particles.images();
            self.pairs
                .iter()
                .filter(|p| p.touching)
                .map(|p| OldContact {
                    key: (
                        p.i,
                        p.j,
                        p.image + images[p.i as usize] - images[p.j as usize],
                    ),
                    xi: p.xi,
                    n_prev: p.n_prev,
                })
                .collect()
        };
        old.sort_by(|a, b| key_cmp(&a.key, &b.key));
        wrap_all(cell, particles);
        self.cutoff = 2.0 * rmax + self.skin;
        let mut pairs = find_pairs(cell, particles.positions(), self.cutoff);
        let images = particles.images();
        // Attach the history by a sorted merge (new pairs are sorted by
        // (i, j, k), hence by key) and split internal from cross pairs.
        let nblocks = n.div_ceil(BLOCK);
        let mut block_starts = vec![0u32; nblocks + 1];
        let mut cross = Vec::new();
        let mut o = 0;
        let mut w = 0;
        for r in 0..pairs.len() {
            let mut p = pairs[r];
            let key = (
                p.i,
                p.j,
                p.image + images[p.i as usize] - images[p.j as usize],
            );
            while o < old.len() && key_cmp(&old[o].key, &key).is_lt() {
                o += 1;
            }
            if o < old.len() && old[o].key == key {
                p.xi = old[o].xi;
                p.n_prev = old[o].n_prev;
                p.touching = true;
                o += 1;
            }
            let b = p.i as usize / BLOCK;
            if b == p.j as usize / BLOCK {
                block_starts[b + 1] += 1;
                pairs[w] = p;
                w += 1;
            } else {
                cross.push(p);
            }
        }
        pairs.truncate(w);
        pairs.extend_from_slice(&cross);
        for b in 0..nblocks {
            block_starts[b + 1] += block_starts[b];
        }
        let mass = particles.mass();
        self.pair_meff = pairs
            .iter()
            .map(|p| effective_mass(mass[p.i as usize], mass[p.j as usize]))
            .collect();
        self.pairs = pairs;
        self.layout = build_layout(n, block_starts, &cross);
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
fn build_layout(n: usize, block_starts: Vec<u32>, cross: &[PairSlot]) -> Layout {
    let nblocks = n.div_ceil(BLOCK);
    let mut entries: Vec<(u32, u32)> = Vec::with_capacity(2 * cross.len());
    for (k, p) in cross.iter().enumerate() {
        entries.push((p.i, k as u32));
        entries.push((p.j, k as u32 | ROLE_J));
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

fn wrap_all(cell: &Cell, particles: &mut Particles) {
    let wrapped: Vec<(Vector, Image)> = particles
        .positions()
        .iter()
        .map(|r| cell.wrap(*r))
        .collect();
    for (r, (w, _)) in particles.positions_mut().iter_mut().zip(&wrapped) {
        *r = *w;
    }
    for (n, (_, m)) in particles.images_mut().iter_mut().zip(&wrapped) {
        *n += *m;
    }
}

fn new_slot(i: usize, j: usize, image: Image, cell: &Cell) -> PairSlot {
    PairSlot {
        i: i as u32,
        j: j as u32,
        image,
        offset: cell.lattice_vector(image),
        n_prev: Vector::ZERO,
        xi: 0.0,
        touching: false,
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

/// All pairs (i < j, k) with |r_i − r_j − h k| < cutoff, sorted by (i, j, k).
/// Positions must be wrapped into the cell.
pub(crate) fn find_pairs(cell: &Cell, pos: &[Vector], cutoff: Real) -> Vec<PairSlot> {
    let w = cell.widths();
    let nb = [
        (w.x / cutoff).floor() as usize,
        (w.y / cutoff).floor() as usize,
    ];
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
    let chunk = 1024;
    let per_chunk: Vec<Vec<PairSlot>> = (0..n.div_ceil(chunk))
        .into_par_iter()
        .map(|c| {
            let mut out = Vec::new();
            let mut local = Vec::new();
            for i in c * chunk..((c + 1) * chunk).min(n) {
                let (bx, by) = bins[i];
                local.clear();
                // The image of a neighbour follows from the bin offset: a
                // bin reached across the boundary holds the images shifted
                // by one lattice vector (with at least three bins per axis
                // the image within the cut-off is unique).
                for dy in [-1, 0, 1] {
                    let (yb, ky) = wrap_bin(by, dy, nb[1]);
                    for dx in [-1, 0, 1] {
                        let (xb, kx) = wrap_bin(bx, dx, nb[0]);
                        let b = yb * nb[0] + xb;
                        let k = Image::new(kx, ky);
                        let offset = cell.lattice_vector(k);
                        let ri = pos[i];
                        for &j in &members[start[b]..start[b + 1]] {
                            let j = j as usize;
                            if j <= i {
                                continue;
                            }
                            let r = ri - pos[j] - offset;
                            if r.length_squared() < cut2 {
                                local.push(PairSlot {
                                    i: i as u32,
                                    j: j as u32,
                                    image: k,
                                    offset,
                                    n_prev: Vector::ZERO,
                                    xi: 0.0,
                                    touching: false,
                                });
                            }
                        }
                    }
                }
                local.sort_unstable_by_key(|p| (p.j, p.image.x, p.image.y));
                out.extend_from_slice(&local);
            }
            out
        })
        .collect();
    per_chunk.concat()
}

/// All-pairs search over a block of images, for cells too small for bins.
fn find_pairs_all_images(cell: &Cell, pos: &[Vector], cutoff: Real) -> Vec<PairSlot> {
    let w = cell.widths().min_element();
    let m = (cutoff / w).ceil() as i32 + 1;
    let cut2 = cutoff * cutoff;
    let mut out = Vec::new();
    for i in 0..pos.len() {
        for j in i + 1..pos.len() {
            let d = pos[i] - pos[j];
            let base = cell.image_by_rounding(d).1;
            for kx in -m..=m {
                for ky in -m..=m {
                    let k = base + Image::new(kx, ky);
                    if (d - cell.lattice_vector(k)).length_squared() < cut2 {
                        out.push(new_slot(i, j, k, cell));
                    }
                }
            }
        }
    }
    out.sort_unstable_by_key(|p| (p.i, p.j, p.image.x, p.image.y));
    out
}
