//! The pair list in block order: which pairs the force kernel evaluates, in
//! which order, and what it streams per pair.
//!
//! A pair (i < j, k) stands for disk i and the image r_j + h k of disk j:
//! r_ij = r_i − r_j − h k.
//!
//! ## Block layout
//! For the deterministic parallel force evaluation the disks are cut into
//! fixed blocks of [`BLOCK`] consecutive indices (a constant, independent of
//! the thread count), and the list orders its pairs as [pairs inside block
//! 0][pairs inside block 1]…[pairs across blocks], each group sorted by
//! (i, j, k). A pair is internal when both disks are in the block and
//! k = 0, so internal pairs need no lattice vector. [`Layout`] says where
//! each block's pairs start and lists, per block, the cross pairs that
//! involve its disks, in the order in which the gather adds them.
//!
//! ## Storage
//! The kernel streams the pairs at every evaluation, so their hot part is a
//! 32-byte [`PairRecord`] (i, j with a touching bit, and the contact
//! history n_prev and ξ; two records per cache line), and what the kernel
//! does not need per pair lives beside it: the image labels (read at
//! rebuilds), the lattice vectors h k of the cross pairs only, and the
//! effective masses (read only with dashpots).
//!
//! ## Invariants
//! - Records, image labels and effective masses have one entry per pair, in
//!   list order; the lattice vectors one per cross pair, h k for the
//!   current cell (computed at a build and whenever the cell changes).
//! - The layout describes these records: pairs `block_starts[b]..
//!   block_starts[b + 1]` are the internal pairs of block b, all later pairs
//!   are cross pairs, and every cross pair appears in the gather lists twice,
//!   once for i and once for j, sorted by (disk, cross pair).
//! - A record's touching bit is set exactly when its disks overlapped at the
//!   last evaluation; a record without it has ξ = 0.
//! - Disk indices are below [`MAX_DISKS`] (a record keeps the touching bit
//!   in the top bit of j).

use dem_box::Cell;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::contact_law::effective_mass;
use crate::history::{CarriedHistory, ContactHistory, image_of_key, key_image};
use crate::math::{Image, Real, Vector};
use crate::reduce::runs_serially;
use crate::search::FoundPair;

/// Disks per block of the force decomposition.
pub(crate) const BLOCK: usize = 1024;

/// Bit marking, in a gather entry, that the disk is the pair's `j`.
const ROLE_J: u32 = 1 << 31;

/// Bit marking, in [`PairRecord`]'s second index, a touching pair.
const TOUCHING: u32 = 1 << 31;

/// The largest number of disks a list indexes (indices below [`TOUCHING`]).
pub(crate) const MAX_DISKS: usize = TOUCHING as usize;

/// One pair as the force kernel streams it: the disks, whether they touched
/// at the last evaluation, and the contact history (32 bytes, aligned so
/// that two share a cache line). The public view of a pair, with its image
/// and lattice vector, is [`NeighborPair`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[repr(C, align(32))]
pub(crate) struct PairRecord {
    /// First disk (i < j).
    pub(crate) i: u32,
    /// Second disk, with [`TOUCHING`] set for a touching pair.
    j_touching: u32,
    /// Unit normal at the last force evaluation (touching pairs only).
    pub(crate) n_prev: Vector,
    /// Signed tangential spring ξ (zero unless touching).
    pub(crate) xi: Real,
}

impl PairRecord {
    /// A pair without contact history.
    fn new(i: u32, j: u32) -> PairRecord {
        PairRecord {
            i,
            j_touching: j,
            n_prev: Vector::ZERO,
            xi: 0.0,
        }
    }

    /// A touching pair carrying the history of an earlier evaluation.
    fn with_history(h: &ContactHistory) -> PairRecord {
        PairRecord {
            i: h.i,
            j_touching: h.j | TOUCHING,
            n_prev: h.n_prev,
            xi: h.xi,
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

/// One pair of the neighbour list with its contact history, as
/// [`crate::NeighborList::pairs`] hands it out (assembled from the list's
/// records, image labels and lattice vectors).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NeighborPair {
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
    /// Rolling spring ξ_r (zero unless touching with rolling resistance).
    pub xi_roll: Real,
    /// Whether the disks overlapped at the last evaluation.
    pub touching: bool,
}

/// Block structure of the pair list (see the module docs).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Layout {
    /// Start of the internal pairs of every block; the last entry is the
    /// start of the cross pairs.
    block_starts: Vec<u32>,
    /// Gather entries, sorted by (disk, cross-pair index): the disk, and the
    /// cross-pair index with [`ROLE_J`] when the disk is the pair's j.
    gather_disk: Vec<u32>,
    gather_pair: Vec<u32>,
    /// Range of the gather entries of every block's disks.
    gather_block: Vec<u32>,
}

/// One cross pair's contribution to one of its disks.
#[derive(Debug, Clone, Copy)]
pub(crate) struct GatherEntry {
    /// The disk.
    pub(crate) disk: usize,
    /// Index of the pair among the cross pairs.
    pub(crate) cross: usize,
    /// Whether the disk is the pair's j (else its i).
    pub(crate) as_j: bool,
}

impl Layout {
    /// The layout of a list without pairs (or whose pairs are all cross
    /// pairs without gather lists, until the next build).
    fn empty() -> Layout {
        Layout {
            block_starts: vec![0],
            gather_disk: Vec::new(),
            gather_pair: Vec::new(),
            gather_block: Vec::new(),
        }
    }

    /// The layout of `n` disks whose internal pairs start at `block_starts`,
    /// with the gather lists of the cross pairs `cross`.
    fn new(n: usize, block_starts: Vec<u32>, cross: &[PairRecord]) -> Layout {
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
            gather_disk: entries.iter().map(|e| e.0).collect(),
            gather_pair: entries.iter().map(|e| e.1).collect(),
            gather_block,
        }
    }

    /// Number of blocks.
    pub(crate) fn blocks(&self) -> usize {
        self.block_starts.len() - 1
    }

    /// Index of the first cross pair.
    pub(crate) fn cross_start(&self) -> usize {
        self.block_starts.last().map_or(0, |&s| s as usize)
    }

    /// Number of internal pairs of block `b`.
    fn block_len(&self, b: usize) -> usize {
        (self.block_starts[b + 1] - self.block_starts[b]) as usize
    }

    /// The contributions of the cross pairs to the disks of block `b`, by
    /// disk and, for each disk, in cross-pair order.
    #[inline]
    pub(crate) fn gather(&self, b: usize) -> impl Iterator<Item = GatherEntry> + '_ {
        let range = self.gather_block[b] as usize..self.gather_block[b + 1] as usize;
        self.gather_disk[range.clone()]
            .iter()
            .zip(&self.gather_pair[range])
            .map(|(&disk, &entry)| GatherEntry {
                disk: disk as usize,
                cross: (entry & !ROLE_J) as usize,
                as_j: entry & ROLE_J != 0,
            })
    }
}

/// The pairs of a neighbour list in block order, with their contact
/// history, image labels, lattice vectors and effective masses (see the
/// module docs for the invariants).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct PairList {
    records: Vec<PairRecord>,
    /// Image label k of every pair, in list order.
    images: Vec<Image>,
    /// Lattice vector h k of every cross pair, in cross-pair order
    /// (internal pairs have k = 0).
    cross_offsets: Vec<Vector>,
    /// Effective mass m_i m_j/(m_i + m_j) of every pair, in list order,
    /// from the masses at the build.
    masses: Vec<Real>,
    /// Rolling spring ξ_r of every pair, in list order (zero unless
    /// touching; only a law with rolling resistance writes it). Apart from
    /// the records, which the linear law's kernel streams alone.
    #[serde(default)]
    rolling: Vec<Real>,
    layout: Layout,
}

/// The pairs as the force kernel's tasks take them: each block's internal
/// pairs, and the cross pairs with their lattice vectors.
pub(crate) struct KernelPairs<'a> {
    /// Every block's internal pairs, their effective masses and rolling
    /// springs, in block order.
    pub(crate) blocks: Vec<BlockPairs<'a>>,
    /// The cross pairs.
    pub(crate) cross: &'a mut [PairRecord],
    /// Their lattice vectors h k.
    pub(crate) cross_offsets: &'a [Vector],
    /// Their effective masses.
    pub(crate) cross_masses: &'a [Real],
    /// Their rolling springs.
    pub(crate) cross_rolling: &'a mut [Real],
    /// The layout, for the gather.
    pub(crate) layout: &'a Layout,
}

/// One block's internal pairs as the kernel takes them.
pub(crate) struct BlockPairs<'a> {
    pub(crate) records: &'a mut [PairRecord],
    pub(crate) masses: &'a [Real],
    pub(crate) rolling: &'a mut [Real],
}

impl PairList {
    /// A list without pairs.
    pub(crate) fn empty() -> PairList {
        PairList {
            records: Vec::new(),
            images: Vec::new(),
            cross_offsets: Vec::new(),
            masses: Vec::new(),
            rolling: Vec::new(),
            layout: Layout::empty(),
        }
    }

    /// The list of the pairs `found` (sorted by (i, j, k)) among `n` disks
    /// with wrap counters `images` and masses `mass`, in block order, with
    /// the history that `carried` holds for them and the lattice vectors of
    /// `cell`.
    pub(crate) fn build(
        found: Vec<FoundPair>,
        n: usize,
        images: &[Image],
        mass: &[Real],
        mut carried: CarriedHistory,
        cell: &Cell,
    ) -> PairList {
        let nblocks = n.div_ceil(BLOCK);
        let mut block_starts = vec![0u32; nblocks + 1];
        let mut records = Vec::with_capacity(found.len());
        let mut pair_images = Vec::with_capacity(found.len());
        let mut rolling = Vec::with_capacity(found.len());
        let (mut cross, mut cross_images, mut cross_rolling) = (Vec::new(), Vec::new(), Vec::new());
        for f in found {
            let key = key_image(f.image, images[f.i as usize], images[f.j as usize]);
            let (p, xi_roll) = match carried.take(f.i, f.j, key) {
                Some(h) => (PairRecord::with_history(&h), h.xi_roll),
                None => (PairRecord::new(f.i, f.j), 0.0),
            };
            let b = f.i as usize / BLOCK;
            if b == f.j as usize / BLOCK && f.image == Image::ZERO {
                block_starts[b + 1] += 1;
                records.push(p);
                pair_images.push(f.image);
                rolling.push(xi_roll);
            } else {
                cross.push(p);
                cross_images.push(f.image);
                cross_rolling.push(xi_roll);
            }
        }
        for b in 0..nblocks {
            block_starts[b + 1] += block_starts[b];
        }
        let layout = Layout::new(n, block_starts, &cross);
        records.append(&mut cross);
        pair_images.append(&mut cross_images);
        rolling.append(&mut cross_rolling);
        let mut list = PairList {
            masses: effective_masses(&records, mass),
            rolling,
            records,
            images: pair_images,
            cross_offsets: Vec::new(),
            layout,
        };
        list.refresh_offsets(cell);
        list
    }

    /// The list of the contacts `history` between disks with wrap counters
    /// `images` and masses `mass`, all as cross pairs at h k = 0 until the
    /// next build gives them blocks and lattice vectors (the history must
    /// have been validated).
    pub(crate) fn restored(
        history: &[ContactHistory],
        images: &[Image],
        mass: &[Real],
    ) -> PairList {
        let records: Vec<PairRecord> = history.iter().map(PairRecord::with_history).collect();
        PairList {
            images: history
                .iter()
                .map(|h| image_of_key(h.key_image, images[h.i as usize], images[h.j as usize]))
                .collect(),
            cross_offsets: vec![Vector::ZERO; records.len()],
            masses: effective_masses(&records, mass),
            rolling: history.iter().map(|h| h.xi_roll).collect(),
            records,
            layout: Layout::empty(),
        }
    }

    /// Index of the first cross pair.
    fn cross_start(&self) -> usize {
        self.layout.cross_start()
    }

    /// The lattice vector h k of pair `k` (zero for internal pairs).
    fn offset(&self, k: usize) -> Vector {
        k.checked_sub(self.cross_start())
            .and_then(|c| self.cross_offsets.get(c))
            .copied()
            .unwrap_or(Vector::ZERO)
    }

    /// Every pair with its history, in list order.
    pub(crate) fn view(&self) -> impl ExactSizeIterator<Item = NeighborPair> + '_ {
        self.records
            .iter()
            .zip(&self.images)
            .zip(&self.rolling)
            .enumerate()
            .map(move |(k, ((p, &image), &xi_roll))| NeighborPair {
                i: p.i,
                j: p.j(),
                image,
                offset: self.offset(k),
                n_prev: p.n_prev,
                xi: p.xi,
                xi_roll,
                touching: p.touching(),
            })
    }

    /// Number of touching pairs.
    pub(crate) fn touching(&self) -> usize {
        self.records.iter().filter(|p| p.touching()).count()
    }

    /// The touching pairs of every disk among `n` (all the list's disks
    /// are below `n`), split between the threads when the evaluation is:
    /// the counts are integers, so the same on any pool.
    pub(crate) fn contacts_per_disk(&self, n: usize) -> Vec<u32> {
        let count = |records: &[PairRecord]| {
            let mut z = vec![0u32; n];
            for p in records.iter().filter(|p| p.touching()) {
                z[p.i as usize] += 1;
                z[p.j() as usize] += 1;
            }
            z
        };
        if runs_serially(n) {
            return count(&self.records);
        }
        let piece = self
            .records
            .len()
            .div_ceil(rayon::current_num_threads())
            .max(1);
        self.records.par_chunks(piece).map(count).reduce(
            || vec![0; n],
            |mut a, b| {
                a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
                a
            },
        )
    }

    /// The history of every touching pair, in list order, keyed with the
    /// disks' wrap counters `images`.
    pub(crate) fn history<'a>(
        &'a self,
        images: &'a [Image],
    ) -> impl Iterator<Item = ContactHistory> + 'a {
        self.records
            .iter()
            .zip(&self.images)
            .zip(&self.rolling)
            .filter(|((p, _), _)| p.touching())
            .map(|((p, &k), &xi_roll)| ContactHistory {
                i: p.i,
                j: p.j(),
                key_image: key_image(k, images[p.i as usize], images[p.j() as usize]),
                xi: p.xi,
                n_prev: p.n_prev,
                xi_roll,
            })
    }

    /// The first pair (its index, i and j) that names a disk beyond the
    /// first `n`, if any.
    pub(crate) fn first_beyond(&self, n: usize) -> Option<(usize, u32, u32)> {
        self.records
            .iter()
            .enumerate()
            .find(|(_, p)| p.j() as usize >= n)
            .map(|(index, p)| (index, p.i, p.j()))
    }

    /// Computes the lattice vectors h k of the cross pairs for `cell`.
    pub(crate) fn refresh_offsets(&mut self, cell: &Cell) {
        let cross = &self.images[self.cross_start()..];
        self.cross_offsets.clear();
        self.cross_offsets
            .extend(cross.iter().map(|&k| cell.lattice_vector(k)));
    }

    /// Points every touching pair's stored normal along its current branch
    /// vector r_i − r_j − h k (the lattice vectors must be current).
    pub(crate) fn rereference_normals(&mut self, positions: &[Vector]) {
        for k in 0..self.records.len() {
            if !self.records[k].touching() {
                continue;
            }
            let offset = self.offset(k);
            let p = &mut self.records[k];
            // The force kernel's arithmetic for the normal, so that the next
            // evaluation sees a turn of exactly zero.
            let r = positions[p.i as usize] - positions[p.j() as usize] - offset;
            let d = r.length_squared().sqrt();
            if d > 0.0 {
                p.n_prev = r * (1.0 / d);
            }
        }
    }

    /// The image labels relabelled by `f`, or `None` if `f` fails for one.
    pub(crate) fn relabelled_images(
        &self,
        f: impl Fn(Image) -> Option<Image>,
    ) -> Option<Vec<Image>> {
        self.images.iter().map(|&k| f(k)).collect()
    }

    /// Replaces the image labels (one per pair, from
    /// [`PairList::relabelled_images`]); the lattice vectors are stale
    /// until [`PairList::refresh_offsets`] or the next build.
    pub(crate) fn set_images(&mut self, images: Vec<Image>) {
        debug_assert_eq!(images.len(), self.records.len());
        self.images = images;
    }

    /// The pairs split as the force kernel's tasks take them.
    pub(crate) fn for_kernel(&mut self) -> KernelPairs<'_> {
        let cross_start = self.cross_start();
        let (mut rest, cross) = self.records.split_at_mut(cross_start);
        let (mut rest_masses, cross_masses) = self.masses.split_at(cross_start);
        let (mut rest_rolling, cross_rolling) = self.rolling.split_at_mut(cross_start);
        let mut blocks = Vec::with_capacity(self.layout.blocks());
        for b in 0..self.layout.blocks() {
            let len = self.layout.block_len(b);
            let (records, tail) = rest.split_at_mut(len);
            rest = tail;
            let (masses, tail) = rest_masses.split_at(len);
            rest_masses = tail;
            let (rolling, tail) = rest_rolling.split_at_mut(len);
            rest_rolling = tail;
            blocks.push(BlockPairs {
                records,
                masses,
                rolling,
            });
        }
        debug_assert_eq!(self.cross_offsets.len(), cross.len());
        KernelPairs {
            blocks,
            cross,
            cross_offsets: &self.cross_offsets,
            cross_masses,
            cross_rolling,
            layout: &self.layout,
        }
    }
}

/// The effective mass of every pair of `records` with disk masses `mass`.
fn effective_masses(records: &[PairRecord], mass: &[Real]) -> Vec<Real> {
    records
        .iter()
        .map(|p| effective_mass(mass[p.i as usize], mass[p.j() as usize]))
        .collect()
}
