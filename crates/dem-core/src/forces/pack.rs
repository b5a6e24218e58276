//! The packing pass: the disks as the kernel reads them, one cache line per
//! disk, packed in the same pass that runs the integrator's update and tests
//! the Verlet-list displacement bound, so that a step reads the disks from
//! memory once.
//!
//! ## Invariants
//! - After [`prepare`], the list is valid for the disks as the update left
//!   them and `disks[i]` is disk i: its current position (wrapped, if the
//!   list was just rebuilt), velocity, radius, ω and the rotation Δθ since
//!   the last evaluation; the reference angles are the current angles.
//! - The update is element-wise, so running it chunk by chunk inside the
//!   pass gives the bits of a separate pass before the evaluation.

use dem_box::Cell;
use glam::DMat2;

use crate::error::CoreError;
use crate::math::{Real, Vector};
use crate::neighbors::{NeighborList, moved_beyond};
use crate::particles::{Particles, ParticlesMut};
use crate::reduce::runs_serially;
use crate::schedule::run_tasks;

/// One disk's inputs of the force kernel, packed in one cache line so that
/// a pair touches two lines and two bounds checks instead of ten; the two
/// rows of four are what the kernel transposes into its lanes (see
/// `shuffle`).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
pub(crate) struct PackedDisk {
    /// (x, y, v_x, v_y).
    pub(crate) translation: [Real; 4],
    /// (R, ω, Δθ, 0), with Δθ the rotation since the last evaluation: the
    /// radius rides with the rotation because both make the lever arms.
    pub(crate) rotation: [Real; 4],
}

impl PackedDisk {
    #[inline(always)]
    fn new(pos: Vector, vel: Vector, radius: Real, omega: Real, dtheta: Real) -> PackedDisk {
        PackedDisk {
            translation: [pos.x, pos.y, vel.x, vel.y],
            rotation: [radius, omega, dtheta, 0.0],
        }
    }

    /// The position.
    #[inline(always)]
    pub(crate) fn pos(&self) -> Vector {
        Vector::new(self.translation[0], self.translation[1])
    }

    #[inline(always)]
    fn set_pos(&mut self, r: Vector) {
        [self.translation[0], self.translation[1]] = [r.x, r.y];
    }

    /// The velocity.
    #[inline(always)]
    pub(crate) fn vel(&self) -> Vector {
        Vector::new(self.translation[2], self.translation[3])
    }

    /// The radius R.
    #[inline(always)]
    pub(crate) fn radius(&self) -> Real {
        self.rotation[0]
    }

    /// The angular velocity ω.
    #[inline(always)]
    pub(crate) fn omega(&self) -> Real {
        self.rotation[1]
    }

    /// The rotation Δθ since the last evaluation.
    #[inline(always)]
    pub(crate) fn dtheta(&self) -> Real {
        self.rotation[2]
    }
}

/// Disks per chunk of the packing pass: small enough that a chunk's arrays
/// stay in L1 between the update and the packing (element-wise, so the
/// chunking changes no result).
const PACK_CHUNK: usize = 512;

/// An integrator's element-wise update of a run of disks (its kicks and
/// drift), run inside the packing pass right before the run is packed
/// ([`crate::System::update_and_compute_forces`]): the disks are then read
/// from memory once per step instead of twice. It is called with the index
/// of the run's first disk and a view of the run, once for every disk; it
/// must update each disk from that disk's own data (and data indexed by
/// it), so that how the disks are cut into runs, and which thread takes
/// which, changes no result.
pub type DiskUpdate<'a> = dyn Fn(usize, &mut ParticlesMut<'_>) + Sync + 'a;

/// One chunk of the packing pass: its first disk's index, its disks, their
/// packed copies, their reference angles and their fractional positions at
/// the last build.
type PackChunk<'a> = (
    usize,
    ((ParticlesMut<'a>, &'a mut [PackedDisk]), &'a mut [Real]),
    &'a [Vector],
);

/// Runs `update` (if any) over every disk and packs the disks into `disks`,
/// taking the rotations since the last evaluation (the current angles
/// become the reference). Returns whether some disk moved beyond the
/// displacement `limit` since the last build (if a limit is given, see
/// `NeighborList::displacement_limit`), from the packed positions, and the
/// largest radius packed.
fn pack(
    list: &mut NeighborList,
    disks: &mut Vec<PackedDisk>,
    h: DMat2,
    particles: &mut Particles,
    update: Option<&DiskUpdate<'_>>,
    limit: Option<Real>,
) -> (bool, Real) {
    let n = particles.len();
    let (angles, ref_frac) = list.packing_references();
    disks.resize(n, PackedDisk::default());
    let chunk = |(first, ((mut q, b), tr), s0): PackChunk| {
        if let Some(f) = update {
            f(first, &mut q);
        }
        let src = q
            .pos
            .iter()
            .zip(&*q.vel)
            .zip(q.radius)
            .zip(&*q.omega)
            .zip(&*q.theta);
        let mut rmax: Real = 0.0;
        for ((b, tr), ((((&pos, &vel), &radius), &omega), &theta)) in b.iter_mut().zip(tr).zip(src)
        {
            rmax = rmax.max(radius);
            *b = PackedDisk::new(pos, vel, radius, omega, theta - *tr);
            *tr = theta;
        }
        let moved = match limit {
            Some(limit) => q
                .pos
                .iter()
                .zip(s0)
                .map(|(r, s0)| moved_beyond(*r, *s0, h, limit) as usize)
                .sum(),
            None => 0,
        };
        (moved, rmax)
    };
    let reduce = |(m1, r1): (usize, Real), (m2, r2): (usize, Real)| (m1 + m2, r1.max(r2));
    // Without a limit nothing is tested and the references may be stale:
    // every chunk gets an empty slice.
    let refs: &[Vector] = if limit.is_some() { ref_frac } else { &[] };
    let chunks = particles.view_mut().into_chunks(PACK_CHUNK);
    let ref_chunks = refs.chunks(PACK_CHUNK).chain(std::iter::repeat(&[][..]));
    let chunks: Vec<PackChunk> = chunks
        .into_iter()
        .zip(disks.chunks_mut(PACK_CHUNK))
        .zip(angles.chunks_mut(PACK_CHUNK))
        .zip(ref_chunks)
        .enumerate()
        .map(|(c, (q, s0))| (c * PACK_CHUNK, q, s0))
        .collect();
    let (moved, rmax) = run_tasks(runs_serially(n), chunks, |_| 1, chunk)
        .into_iter()
        .fold((0, 0.0), reduce);
    (moved > 0, rmax)
}

/// Brings the list up to date for the disks as `update` leaves them and
/// packs them into `disks`: one fused pass in the usual case, a rebuild
/// (and a refresh of the packed positions, which the rebuild wraps) when
/// the disks moved too far or the cell changed too much.
pub(crate) fn prepare(
    list: &mut NeighborList,
    disks: &mut Vec<PackedDisk>,
    cell: &Cell,
    particles: &mut Particles,
    update: Option<&DiskUpdate<'_>>,
) -> Result<(), CoreError> {
    let n = particles.len();
    let h = cell.matrix();
    if !list.is_initialised(n) {
        // First use: the rebuild sets the references from the updated disks.
        if let Some(f) = update {
            for (c, mut q) in particles
                .view_mut()
                .into_chunks(PACK_CHUNK)
                .into_iter()
                .enumerate()
            {
                f(c * PACK_CHUNK, &mut q);
            }
        }
        list.rebuild(cell, particles)?;
        pack(list, disks, h, particles, None, None);
        return Ok(());
    }
    let limit = list.strain_limit(cell, n);
    let (moved, rmax) = pack(list, disks, h, particles, update, limit);
    if limit.is_none() || moved || !list.covers_radius(rmax) {
        list.rebuild(cell, particles)?;
        for (b, &r) in disks.iter_mut().zip(particles.positions()) {
            b.set_pos(r);
        }
    }
    Ok(())
}
