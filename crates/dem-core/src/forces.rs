//! Deterministic force evaluation.
//!
//! The disks are cut into fixed blocks of [`BLOCK`] consecutive indices (a
//! constant, independent of the thread count). The neighbour list orders its
//! pairs as [internal pairs of block 0][internal pairs of block 1]…[cross
//! pairs], each group sorted by (i, j, k) (see `NeighborList::rebuild`).
//!
//! 1. Every block's internal pairs are evaluated by one task that zeroes the
//!    block's forces and torques and scatters into them directly, in pair
//!    order; the cross pairs are evaluated in fixed chunks into a persistent
//!    per-pair buffer, whose entry is zero unless the pair touches (only
//!    touching pairs and contacts that ended are written). All these tasks
//!    are independent and run in parallel; each block is listed with the
//!    cross chunks that start in it, so that the thread that packs a block's
//!    disks mostly also evaluates its pairs (see `schedule`).
//! 2. Per block, the cross contributions of its disks are then added in
//!    cross-pair order.
//!
//! One thread runs exactly the same tasks in the same order, so every disk
//! receives the same numbers in the same order on any pool and the forces
//! are bit-identical for any number of threads. The totals are reduced task
//! by task in task order.
//!
//! Before phase 1 the per-disk inputs (position, velocity, radius, ω and the
//! rotation Δθ since the last evaluation) are packed into one cache line per
//! disk. The kernel works on sub-chunks of [`SUB`] pairs in two passes: the
//! squared separations of four pairs at a time, which compacts the touching
//! pairs (and, apart, the others, of which only contacts that just ended are
//! written: a masked write of every pair cost 4 % on one thread), then the
//! contact law on the touching pairs only, four pairs at a time in SIMD
//! lanes (`wide::f64x4`, safe code; the four disk and pair records loaded as
//! 4 × 4 transposes, see `lanes`) with the Coulomb cap and the history reset
//! as lane selects; in both passes the last pairs of a sub-chunk (fewer
//! than four) are taken one by one. Both paths perform the IEEE operations
//! of the public scalar law in the same order, so they agree bit for bit
//! (tested against `contact_force` and `spring_increment`).

use dem_box::Cell;
use glam::DMat2;
use wide::{CmpGt, CmpLe, CmpLt, f64x4};

use crate::contact_law::{ContactGeometry, ContactParams, contact_velocities, spring_increment};
use crate::lanes::{compress, compress_lanes, select_signed, transpose};
use crate::math::{Real, Vector, perp};
use crate::neighbors::{Layout, ListPair, NeighborList, decode_gather, moved_beyond};
use crate::particles::ParticlesMut;
use crate::schedule::run_tasks;
use crate::{CoreError, Particles};

/// Disks per block of the force decomposition.
pub(crate) const BLOCK: usize = 1024;

/// Pairs per sub-chunk of the kernel passes (scratch stays in L1); a power
/// of two.
const SUB: usize = 128;

/// Cross pairs per parallel task.
const CROSS_CHUNK: usize = 1024;

/// Below this many disks an evaluation runs on the calling thread even in a
/// larger pool: waking the workers for its four short phases costs more
/// than they save (measured on 2 000 disks and two threads: 0.15 ms per
/// FIRE iteration in parallel, 0.09 ms serially). The tasks are the same
/// either way, so the results are too.
pub(crate) const PARALLEL_MIN_DISKS: usize = 3 * BLOCK;

/// Whether a pass over `n` disks runs serially (see [`PARALLEL_MIN_DISKS`]).
#[inline]
pub(crate) fn serial(n: usize) -> bool {
    n < PARALLEL_MIN_DISKS || rayon::current_num_threads() == 1
}

/// Per-pair result of a cross pair: force on i and the negated torques
/// ρ_i f_t = −T_i and ρ_j f_t = −T_j (all zero unless touching).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct PairResult {
    force: Vector,
    torque_i: Real,
    torque_j: Real,
}

/// Per-disk data of one evaluation, packed in one cache line so that a pair
/// touches two lines and two bounds checks instead of ten: `lo` is
/// (x, y, v_x, v_y), `hi` is (R, ω, Δθ, 0) with Δθ the rotation since the
/// last evaluation (rows of four that the contact law transposes into its
/// lanes, see [`crate::lanes`]).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
pub(crate) struct Body {
    lo: [Real; 4],
    hi: [Real; 4],
}

impl Body {
    #[inline(always)]
    fn new(pos: Vector, vel: Vector, radius: Real, omega: Real, dtheta: Real) -> Body {
        Body {
            lo: [pos.x, pos.y, vel.x, vel.y],
            hi: [radius, omega, dtheta, 0.0],
        }
    }

    #[inline(always)]
    fn pos(&self) -> Vector {
        Vector::new(self.lo[0], self.lo[1])
    }

    #[inline(always)]
    fn set_pos(&mut self, r: Vector) {
        [self.lo[0], self.lo[1]] = [r.x, r.y];
    }

    #[inline(always)]
    fn vel(&self) -> Vector {
        Vector::new(self.lo[2], self.lo[3])
    }

    #[inline(always)]
    fn radius(&self) -> Real {
        self.hi[0]
    }

    #[inline(always)]
    fn omega(&self) -> Real {
        self.hi[1]
    }

    #[inline(always)]
    fn dtheta(&self) -> Real {
        self.hi[2]
    }
}

/// Disks per chunk of the packing pass: small enough that a chunk's arrays
/// stay in L1 between the prepass and the packing (5 % faster than 2 048
/// on one thread; element-wise, so the chunking changes no result).
const BODY_CHUNK: usize = 512;

/// An element-wise update of a chunk of disks run inside the packing pass,
/// right before the chunk is packed (an integrator's kicks and drift): the
/// disks are then read from memory once per step instead of twice.
pub(crate) type Prepass = dyn Fn(&mut ParticlesMut<'_>) + Sync;

/// Totals of one force evaluation, reduced in a fixed order.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ForceTotals {
    /// Number of touching contacts.
    pub contacts: usize,
    /// Sum of the normal forces Σ f_n over contacts.
    pub normal_force_sum: Real,
}

impl ForceTotals {
    /// Mean normal force ⟨f_n⟩ (0 without contacts).
    pub fn mean_normal_force(&self) -> Real {
        if self.contacts == 0 {
            0.0
        } else {
            self.normal_force_sum / self.contacts as Real
        }
    }

    fn add(self, other: ForceTotals) -> ForceTotals {
        ForceTotals {
            contacts: self.contacts + other.contacts,
            normal_force_sum: self.normal_force_sum + other.normal_force_sum,
        }
    }
}

/// Scratch of one sub-chunk: its touching pairs (slot and |r|², structure
/// of arrays) and, apart, the slots of the others. Only what pass 2 cannot
/// reload from the disks is kept: the separation and the radii are cheaper
/// to recompute there than to store and load (4 % on the step).
struct Scratch {
    idx: [u32; SUB],
    /// The pairs that do not touch.
    gone: [u32; SUB],
    /// |r|².
    d2: [Real; SUB],
}

impl Scratch {
    fn new() -> Scratch {
        Scratch {
            idx: [0; SUB],
            gone: [0; SUB],
            d2: [0.0; SUB],
        }
    }
}

/// The separation r_ij = r_i − r_j − h k of the pair in `slot` of a
/// sub-chunk whose lattice vectors h k are `off` (k = 0 without `OFFSET`).
#[inline(always)]
fn separation<const OFFSET: bool>(bi: &Body, bj: &Body, off: &[Vector], slot: usize) -> Vector {
    if OFFSET {
        bi.pos() - bj.pos() - off[slot]
    } else {
        bi.pos() - bj.pos()
    }
}

/// The force law of [`crate::contact_force`] with the same arithmetic, the
/// Coulomb cap written as selects: returns (f_n, f_t) and updates `xi`.
/// `FRICTION` is `!p.is_frictionless()`, hoisted out of the pair loop.
#[inline(always)]
fn law<const FRICTION: bool>(
    p: &ContactParams,
    overlap: Real,
    vn: Real,
    vt: Real,
    meff: Real,
    xi: &mut Real,
) -> (Real, Real) {
    let fn_ = p.kn * overlap - p.gamma_n * meff * vn;
    if !FRICTION {
        *xi = 0.0;
        return (fn_, 0.0);
    }
    let kt = p.kt();
    let damp_t = p.gamma_t * meff * vt;
    let trial = -kt * *xi - damp_t;
    let cap = p.mu * fn_.max(0.0);
    let stick = trial.abs() <= cap;
    let ft = if stick { trial } else { cap.copysign(trial) };
    if !stick {
        *xi = -(ft + damp_t) / kt;
    }
    (fn_, ft)
}

/// SIMD width of the contact law.
const LANES: usize = 4;

/// What the contact law gives for one touching pair.
#[derive(Clone, Copy, Default)]
struct LaneOut {
    normal: Vector,
    xi: Real,
    fn_: Real,
    force: Vector,
    torque_i: Real,
    torque_j: Real,
}

/// The geometry, spring increment and contact law of the scalar loop for
/// the `LANES` compacted pairs `t..t + LANES` of `s`, lane by lane with
/// exactly the scalar arithmetic (IEEE operations in the same order, the
/// branches as selects), so the results are bit for bit those of the
/// scalar loop. The rare large turns get their exact angle from `atan2`.
#[inline(always)]
fn law_lanes<const DAMPED: bool, const FRICTION: bool, const OFFSET: bool>(
    p: &ContactParams,
    s: &Scratch,
    t: usize,
    sub: &[ListPair],
    meff: &[Real],
    d: &[Body],
    off: &[Vector],
) -> [LaneOut; LANES] {
    #[inline(always)]
    fn gather(f: impl Fn(usize) -> Real) -> f64x4 {
        f64x4::new([f(0), f(1), f(2), f(3)])
    }
    let slots: [&ListPair; LANES] = std::array::from_fn(|l| &sub[s.idx[t + l] as usize]);
    let bi: [&Body; LANES] = std::array::from_fn(|l| &d[slots[l].i as usize]);
    let bj: [&Body; LANES] = std::array::from_fn(|l| &d[slots[l].j() as usize]);
    let distance = f64x4::new(std::array::from_fn(|l| s.d2[t + l])).sqrt();
    let inv = f64x4::ONE / distance;
    // The lanes of the disks' and the pairs' fields, as 4 × 4 transposes;
    // the separation and the radii sum are recomputed from them (as in
    // pass 1) rather than kept in the scratch.
    let [rx, ry, vx, vy] = differences::<OFFSET>(bi, bj, |l| off[s.idx[t + l] as usize]);
    let [ri, wi, dthi, _] = transpose(bi.map(|b| b.hi));
    let [rj, wj, dthj, _] = transpose(bj.map(|b| b.hi));
    let sum = ri + rj;
    let nx = rx * inv;
    let ny = ry * inv;
    let overlap = sum - distance;
    let half = f64x4::splat(0.5);
    let [was_touching, ax, ay, xi_prev] = transpose(slots.map(ListPair::as_lanes));
    let lever_i = ri - half * overlap;
    let lever_j = rj - half * overlap;
    // turn_angle(n_prev, n): the arcsine series, atan2 where it does not apply.
    let sn = ax * ny - ay * nx;
    let cs = ax * nx + ay * ny;
    let s2 = sn * sn;
    let series =
        f64x4::splat(1.0 / 6.0) + s2 * (f64x4::splat(3.0 / 40.0) + s2 * f64x4::splat(5.0 / 112.0));
    let mut angle = sn * (f64x4::ONE + s2 * series);
    let small = cs.cmp_gt(f64x4::ZERO) & sn.abs().cmp_lt(f64x4::splat(1e-2));
    if !small.all() {
        let (sa, ca, ok) = (sn.to_array(), cs.to_array(), small.to_array());
        let mut a = angle.to_array();
        for l in 0..LANES {
            if ok[l].to_bits() == 0 {
                a[l] = sa[l].atan2(ca[l]);
            }
        }
        angle = f64x4::new(a);
    }
    let inc = distance * angle - (lever_i * dthi + lever_j * dthj);
    let mut xi = select_signed(was_touching, xi_prev + inc);
    let (vn, vt, m) = if DAMPED {
        let vn = vx * nx + vy * ny;
        // v·t with t = (−n_y, n_x): (−v_x n_y) + v_y n_x = v_y n_x − v_x n_y.
        let vt = (vy * nx - vx * ny) - (lever_i * wi + lever_j * wj);
        (vn, vt, gather(|l| meff[s.idx[t + l] as usize]))
    } else {
        (f64x4::ZERO, f64x4::ZERO, f64x4::ZERO)
    };
    let fn_ = f64x4::splat(p.kn) * overlap - f64x4::splat(p.gamma_n) * m * vn;
    let ft = if FRICTION {
        let kt = p.kt();
        let damp_t = f64x4::splat(p.gamma_t) * m * vt;
        let trial = f64x4::splat(-kt) * xi - damp_t;
        let cap = f64x4::splat(p.mu) * fn_.max(f64x4::ZERO);
        let stick = trial.abs().cmp_le(cap);
        let slide = cap.copysign(trial);
        // −(f + d)/k_t = (f + d)/(−k_t) exactly: division is sign-symmetric.
        let reset = (slide + damp_t) / f64x4::splat(-kt);
        xi = stick.blend(xi, reset);
        stick.blend(trial, slide)
    } else {
        xi = f64x4::ZERO;
        f64x4::ZERO
    };
    // F = f_n n + f_t t: (f_n n_x + f_t (−n_y), f_n n_y + f_t n_x).
    let fx = fn_ * nx - ft * ny;
    let fy = fn_ * ny + ft * nx;
    let (ti, tj) = (lever_i * ft, lever_j * ft);
    let arrays = [nx, ny, xi, fn_, fx, fy, ti, tj].map(f64x4::to_array);
    std::array::from_fn(|l| LaneOut {
        normal: Vector::new(arrays[0][l], arrays[1][l]),
        xi: arrays[2][l],
        fn_: arrays[3][l],
        force: Vector::new(arrays[4][l], arrays[5][l]),
        torque_i: arrays[6][l],
        torque_j: arrays[7][l],
    })
}

/// Where [`eval_pairs`] puts its results.
trait Sink {
    /// The contact of slot `k` ended since the last evaluation.
    fn ended(&mut self, k: usize);
    /// Slot `k`, disks i and j, touch with force `f` on i and the negated
    /// torques ρ_i f_t, ρ_j f_t (T_i = −ρ_i f_t and T_j = −ρ_j f_t;
    /// subtracting ρ f_t adds the same number as adding −ρ f_t).
    fn contact(&mut self, k: usize, i: usize, j: usize, f: Vector, ti: Real, tj: Real);
}

/// A block's internal pairs scatter into the block's forces and torques.
struct BlockSink<'a> {
    base: usize,
    force: &'a mut [Vector],
    torque: &'a mut [Real],
}

impl Sink for BlockSink<'_> {
    #[inline(always)]
    fn ended(&mut self, _: usize) {}

    #[inline(always)]
    fn contact(&mut self, _: usize, i: usize, j: usize, f: Vector, ti: Real, tj: Real) {
        let (i, j) = (i - self.base, j - self.base);
        self.force[i] += f;
        self.force[j] -= f;
        self.torque[i] -= ti;
        self.torque[j] -= tj;
    }
}

/// Cross pairs write the per-pair buffer. A pair's entry is zero unless it
/// touched at the last evaluation (the list clears the buffer when it is
/// built), so only touching pairs and contacts that ended are written.
struct CrossSink<'a> {
    out: &'a mut [PairResult],
}

impl Sink for CrossSink<'_> {
    #[inline(always)]
    fn ended(&mut self, k: usize) {
        self.out[k] = PairResult::default();
    }

    #[inline(always)]
    fn contact(&mut self, k: usize, _: usize, _: usize, f: Vector, ti: Real, tj: Real) {
        self.out[k] = PairResult {
            force: f,
            torque_i: ti,
            torque_j: tj,
        };
    }
}

/// Evaluates `slots`, updating their history, and hands every contact that
/// ended and every touching pair to `sink`: per sub-chunk the ended ones
/// first, each group in slot order (the touching pairs' order is what makes
/// the block sums deterministic). With `OFFSET` the pairs' lattice vectors
/// h k are `offsets` (one per slot), without it k = 0.
#[inline(always)]
fn eval_pairs<const DAMPED: bool, const FRICTION: bool, const OFFSET: bool>(
    slots: &mut [ListPair],
    offsets: &[Vector],
    meff: &[Real],
    d: &[Body],
    p: &ContactParams,
    mut sink: impl Sink,
) -> ForceTotals {
    let mut totals = ForceTotals::default();
    let mut s = Scratch::new();
    for (c, sub) in slots.chunks_mut(SUB).enumerate() {
        // Pass 1: separations; compact the touching pairs and, apart, the
        // others, whose history is reset.
        let (mut m, mut g) = (0, 0);
        let off = if OFFSET {
            &offsets[c * SUB..c * SUB + sub.len()]
        } else {
            &[]
        };
        // Four pairs at a time in SIMD lanes, stored compacted with a lane
        // permute (3–4 % faster than pair by pair, the same arithmetic).
        let quads = sub.len() / LANES * LANES;
        for k in (0..quads).step_by(LANES) {
            let (d2, touch) = squared_separations::<OFFSET>(&sub[k..k + LANES], off, k, d);
            let n = touch.count_ones() as usize;
            let first = k as u32;
            s.idx[m..m + LANES].copy_from_slice(&compress_lanes(touch).map(|l| first + l));
            s.d2[m..m + LANES].copy_from_slice(&compress(d2, touch).to_array());
            s.gone[g..g + LANES].copy_from_slice(&compress_lanes(!touch).map(|l| first + l));
            m += n;
            g += LANES - n;
        }
        for (k, slot) in sub.iter().enumerate().skip(quads) {
            let (i, j) = (slot.i as usize, slot.j() as usize);
            let (bi, bj) = (&d[i], &d[j]);
            let r = separation::<OFFSET>(bi, bj, off, k);
            let d2 = r.length_squared();
            let sum = bi.radius() + bj.radius();
            let touch = d2 < sum * sum;
            // m ≤ k < SUB, so the mask only proves the index in bounds.
            let m_ = m & (SUB - 1);
            s.idx[m_] = k as u32;
            s.d2[m_] = d2;
            m += touch as usize;
            // The others, compacted too, are reset below (a branch here
            // mispredicts; masked writes of every slot cost more).
            s.gone[g & (SUB - 1)] = k as u32;
            g += !touch as usize;
        }
        for &k in &s.gone[..g] {
            // Only contacts that just ended have history to reset; the
            // others are left clean (not written back to memory).
            let slot = &mut sub[k as usize];
            if slot.touching() {
                slot.clear();
                sink.ended(c * SUB + k as usize);
            }
        }
        // Pass 2: the contact law on the touching pairs, four at a time in
        // SIMD lanes (square roots and divisions included: 3–4 % faster than
        // a pass of their own), the rest one by one (the same arithmetic).
        totals.contacts += m;
        let quads = m / LANES * LANES;
        for t in (0..quads).step_by(LANES) {
            let out =
                law_lanes::<DAMPED, FRICTION, OFFSET>(p, &s, t, sub, &meff[c * SUB..], d, off);
            for (l, o) in out.iter().enumerate() {
                let k = s.idx[t + l] as usize;
                let slot = &mut sub[k];
                slot.set_touching();
                slot.n_prev = o.normal;
                slot.xi = o.xi;
                totals.normal_force_sum += o.fn_;
                sink.contact(
                    c * SUB + k,
                    slot.i as usize,
                    slot.j() as usize,
                    o.force,
                    o.torque_i,
                    o.torque_j,
                );
            }
        }
        for (&k, &d2) in s.idx[quads..m].iter().zip(&s.d2[quads..m]) {
            let k = k as usize;
            let distance = d2.sqrt();
            let inv = 1.0 / distance;
            let slot = &mut sub[k];
            let (i, j) = (slot.i as usize, slot.j() as usize);
            let (bi, bj) = (&d[i], &d[j]);
            let r = separation::<OFFSET>(bi, bj, off, k);
            let (ri, rj) = (bi.radius(), bj.radius());
            let overlap = (ri + rj) - distance;
            let g = ContactGeometry {
                normal: r * inv,
                distance,
                overlap,
                lever_i: ri - 0.5 * overlap,
                lever_j: rj - 0.5 * overlap,
            };
            let inc = spring_increment(&g, slot.n_prev, bi.dtheta(), bj.dtheta());
            let mut xi = if slot.touching() { slot.xi + inc } else { 0.0 };
            slot.set_touching();
            slot.n_prev = g.normal;
            let (fn_, ft) = if DAMPED {
                let (vn, vt) = contact_velocities(&g, bi.vel() - bj.vel(), bi.omega(), bj.omega());
                law::<FRICTION>(p, overlap, vn, vt, meff[c * SUB + k], &mut xi)
            } else {
                law::<FRICTION>(p, overlap, 0.0, 0.0, 0.0, &mut xi)
            };
            slot.xi = xi;
            totals.normal_force_sum += fn_;
            let f = fn_ * g.normal + ft * perp(g.normal);
            sink.contact(c * SUB + k, i, j, f, g.lever_i * ft, g.lever_j * ft);
        }
    }
    totals
}

/// |r_ij|² of the four pairs `quad` (slots `k..k + LANES` of a sub-chunk
/// whose lattice vectors are `off`), with the operations of
/// [`separation`] and `length_squared`, and the mask of those that touch
/// (bit l: |r|² < (R_i + R_j)²).
#[inline(always)]
fn squared_separations<const OFFSET: bool>(
    quad: &[ListPair],
    off: &[Vector],
    k: usize,
    d: &[Body],
) -> (f64x4, usize) {
    let pair: [&ListPair; LANES] = std::array::from_fn(|l| &quad[l]);
    let bi = pair.map(|p| &d[p.i as usize]);
    let bj = pair.map(|p| &d[p.j() as usize]);
    let [rx, ry, _, _] = differences::<OFFSET>(bi, bj, |l| off[k + l]);
    // (R, ω, Δθ, 0)_i + (…)_j added whole, as in `differences`.
    let sums: [[Real; 4]; LANES] =
        std::array::from_fn(|l| (f64x4::new(bi[l].hi) + f64x4::new(bj[l].hi)).to_array());
    let [sum, _, _, _] = transpose(sums);
    let d2 = rx * rx + ry * ry;
    (d2, d2.cmp_lt(sum * sum).move_mask() as usize)
}

/// The lanes (r_x, r_y, v_x, v_y) of four pairs: r_ij = r_i − r_j − h k
/// with the operations of [`separation`] (lattice vector h k of lane l:
/// `offset(l)`, used only with `OFFSET`) and v_ij = v_i − v_j. The rows
/// (x, y, v_x, v_y)_i − (…)_j are subtracted whole, then transposed: written
/// field by field, the compiler gathered the fields one by one (1–3 % slower).
#[inline(always)]
fn differences<const OFFSET: bool>(
    bi: [&Body; LANES],
    bj: [&Body; LANES],
    offset: impl Fn(usize) -> Vector,
) -> [f64x4; 4] {
    let rows: [[Real; 4]; LANES] = std::array::from_fn(|l| {
        let r = f64x4::new(bi[l].lo) - f64x4::new(bj[l].lo);
        if OFFSET {
            let o = offset(l);
            (r - f64x4::new([o.x, o.y, 0.0, 0.0])).to_array()
        } else {
            r.to_array()
        }
    });
    transpose(rows)
}

/// One independent unit of phase 1.
enum Task<'a> {
    /// Internal pairs of the block whose first disk is `base`, scattered
    /// into the block's forces and torques.
    Block {
        base: usize,
        slots: &'a mut [ListPair],
        meff: &'a [Real],
        force: &'a mut [Vector],
        torque: &'a mut [Real],
    },
    /// A chunk of cross pairs with their lattice vectors, written to the
    /// per-pair buffer.
    Cross {
        slots: &'a mut [ListPair],
        offsets: &'a [Vector],
        meff: &'a [Real],
        out: &'a mut [PairResult],
    },
}

impl Task<'_> {
    /// Pairs of the task (its cost, to first order).
    fn pairs(&self) -> usize {
        match self {
            Task::Block { slots, .. } | Task::Cross { slots, .. } => slots.len(),
        }
    }

    /// The block whose disks the task starts with: the block itself, or that
    /// of a cross chunk's first disk i.
    fn first_block(&self) -> usize {
        match self {
            Task::Block { base, .. } => base / BLOCK,
            Task::Cross { slots, .. } => slots.first().map_or(0, |p| p.i as usize / BLOCK),
        }
    }
}

fn run_task<const DAMPED: bool, const FRICTION: bool>(
    task: Task,
    d: &[Body],
    p: &ContactParams,
) -> ForceTotals {
    match task {
        Task::Block {
            base,
            slots,
            meff,
            force,
            torque,
        } => {
            force.fill(Vector::ZERO);
            torque.fill(0.0);
            let sink = BlockSink {
                base,
                force,
                torque,
            };
            eval_pairs::<DAMPED, FRICTION, false>(slots, &[], meff, d, p, sink)
        }
        Task::Cross {
            slots,
            offsets,
            meff,
            out,
        } => eval_pairs::<DAMPED, FRICTION, true>(slots, offsets, meff, d, p, CrossSink { out }),
    }
}

/// One chunk of the packing pass: its disks, their packed copies, their
/// reference angles and their fractional positions at the last build.
type PackChunk<'a> = (
    ((ParticlesMut<'a>, &'a mut [Body]), &'a mut [Real]),
    &'a [Vector],
);

/// Runs `prepass` (if any) over every disk and packs the disks into the
/// list's [`Body`] buffer, taking the rotations since the last evaluation
/// (the current angles become the reference). Returns whether some disk
/// moved beyond the displacement `limit` since the last build (if a limit
/// is given, see `NeighborList::displacement_limit`), from the packed
/// positions, and the largest radius packed.
fn pack(
    list: &mut NeighborList,
    h: DMat2,
    particles: &mut Particles,
    prepass: Option<&Prepass>,
    limit: Option<Real>,
) -> (bool, Real) {
    let n = particles.len();
    let (bodies, theta_ref, ref_frac) = list.pack_buffers();
    bodies.resize(n, Body::default());
    let chunk = |(((mut q, b), tr), s0): PackChunk| {
        if let Some(f) = prepass {
            f(&mut q);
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
            *b = Body::new(pos, vel, radius, omega, theta - *tr);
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
    let disks = particles.view_mut().into_chunks(BODY_CHUNK);
    let ref_chunks = refs.chunks(BODY_CHUNK).chain(std::iter::repeat(&[][..]));
    let chunks: Vec<PackChunk> = disks
        .into_iter()
        .zip(bodies.chunks_mut(BODY_CHUNK))
        .zip(theta_ref.chunks_mut(BODY_CHUNK))
        .zip(ref_chunks)
        .collect();
    let (moved, rmax) = run_tasks(serial(n), chunks, |_| 1, chunk)
        .into_iter()
        .fold((0, 0.0), reduce);
    (moved > 0, rmax)
}

/// Brings the list up to date for the disks as `prepass` leaves them and
/// packs them: one fused pass in the usual case, a rebuild (and a refresh of
/// the packed positions, which the rebuild wraps) when the disks moved too
/// far or the cell changed too much.
fn prepare(
    list: &mut NeighborList,
    cell: &Cell,
    particles: &mut Particles,
    prepass: Option<&Prepass>,
) -> Result<(), CoreError> {
    let n = particles.len();
    let h = cell.matrix();
    if !list.is_initialised(n) {
        // First use: the rebuild sets the references from the advanced disks.
        if let Some(f) = prepass {
            for mut q in particles.view_mut().into_chunks(BODY_CHUNK) {
                f(&mut q);
            }
        }
        list.rebuild(cell, particles)?;
        pack(list, h, particles, None, None);
        return Ok(());
    }
    let limit = list.strain_limit(cell, n);
    let (moved, rmax) = pack(list, h, particles, prepass, limit);
    if limit.is_none() || moved || !list.covers_radius(rmax) {
        list.rebuild(cell, particles)?;
        let (bodies, _, _) = list.pack_buffers();
        for (b, &r) in bodies.iter_mut().zip(particles.positions()) {
            b.set_pos(r);
        }
    }
    Ok(())
}

/// Applies `prepass` to the disks, rebuilds the list if needed, and
/// evaluates all contact forces and torques into `particles`, updating the
/// contact history.
pub(crate) fn evaluate(
    list: &mut NeighborList,
    cell: &Cell,
    particles: &mut Particles,
    params: &ContactParams,
    prepass: Option<&Prepass>,
) -> Result<ForceTotals, CoreError> {
    prepare(list, cell, particles, prepass)?;
    let damped = params.gamma_n != 0.0 || params.gamma_t != 0.0;
    let (force, torque) = particles.forces_mut();
    let n = force.len();
    let serial = serial(n);
    let nblocks = n.div_ceil(BLOCK);
    let NeighborList {
        pairs,
        cross_offsets,
        layout,
        pair_meff,
        bodies,
        cross_results: results,
        ..
    } = list;
    debug_assert_eq!(layout.block_starts.len(), nblocks + 1);
    debug_assert_eq!(bodies.len(), n);
    debug_assert_eq!(pair_meff.len(), pairs.len());
    let starts = &layout.block_starts;
    let cross_start = starts[nblocks] as usize;
    results.resize(pairs.len() - cross_start, PairResult::default());

    // Phase 1: internal pairs per block and cross chunks, independent tasks.
    let totals = {
        let inputs: &[Body] = bodies;
        let mut tasks = Vec::with_capacity(nblocks + results.len().div_ceil(CROSS_CHUNK));
        let (mut rest, cross) = pairs.split_at_mut(cross_start);
        let (mut rest_meff, cross_meff) = pair_meff.split_at(cross_start);
        for ((b, f), t) in force
            .chunks_mut(BLOCK)
            .enumerate()
            .zip(torque.chunks_mut(BLOCK))
        {
            let len = (starts[b + 1] - starts[b]) as usize;
            let (slots, tail) = rest.split_at_mut(len);
            rest = tail;
            let (meff, tail) = rest_meff.split_at(len);
            rest_meff = tail;
            tasks.push(Task::Block {
                base: b * BLOCK,
                slots,
                meff,
                force: f,
                torque: t,
            });
        }
        debug_assert_eq!(cross_offsets.len(), cross.len());
        for (((slots, offsets), meff), out) in cross
            .chunks_mut(CROSS_CHUNK)
            .zip(cross_offsets.chunks(CROSS_CHUNK))
            .zip(cross_meff.chunks(CROSS_CHUNK))
            .zip(results.chunks_mut(CROSS_CHUNK))
        {
            tasks.push(Task::Cross {
                slots,
                offsets,
                meff,
                out,
            });
        }
        let friction = !params.is_frictionless();
        let run = |task| match (damped, friction) {
            (true, true) => run_task::<true, true>(task, inputs, params),
            (true, false) => run_task::<true, false>(task, inputs, params),
            (false, true) => run_task::<false, true>(task, inputs, params),
            (false, false) => run_task::<false, false>(task, inputs, params),
        };
        // In disk order (each block, then the cross chunks whose first pair
        // starts in it) for the threads' segments; the totals are still
        // reduced in task order.
        let mut ordered: Vec<(usize, Task)> = tasks.into_iter().enumerate().collect();
        ordered.sort_by_key(|(k, t)| (t.first_block(), *k));
        let mut partials = vec![ForceTotals::default(); ordered.len()];
        for (k, r) in run_tasks(serial, ordered, |(_, t)| t.pairs(), |(k, t)| (k, run(t))) {
            partials[k] = r;
        }
        partials
            .into_iter()
            .fold(ForceTotals::default(), ForceTotals::add)
    };

    // Phase 2: cross contributions per block, in cross-pair order.
    let gather = |(b, (f, t))| gather_block(b, f, t, layout, results);
    let blocks: Vec<_> = force
        .chunks_mut(BLOCK)
        .zip(torque.chunks_mut(BLOCK))
        .enumerate()
        .collect();
    run_tasks(serial, blocks, |_| 1, gather);
    Ok(totals)
}

/// Adds the cross contributions of block `b` to its forces `f` and torques
/// `t`, in cross-pair order.
fn gather_block(
    b: usize,
    f: &mut [Vector],
    t: &mut [Real],
    layout: &Layout,
    results: &[PairResult],
) {
    let base = b * BLOCK;
    let range = layout.gather_block[b] as usize..layout.gather_block[b + 1] as usize;
    for (&a, &entry) in layout.gather_particle[range.clone()]
        .iter()
        .zip(&layout.gather_entry[range])
    {
        let a = a as usize - base;
        let (k, is_j) = decode_gather(entry);
        let res = &results[k];
        if is_j {
            f[a] -= res.force;
            t[a] -= res.torque_j;
        } else {
            f[a] += res.force;
            t[a] -= res.torque_i;
        }
    }
}
