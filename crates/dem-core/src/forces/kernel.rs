//! The contact kernel: one task's pairs through the contact law.
//!
//! The pairs are taken in sub-chunks of [`SUB`] (the scratch stays in L1),
//! each in two passes:
//!
//! 1. the squared separations, four pairs at a time, which sort the
//!    sub-chunk's pairs into the touching ones and the others, both
//!    compacted with a lane permute ([`Compacted`]); of the others only the
//!    contacts that just ended are written (their history is reset), since a
//!    masked write of every pair costs more than it saves;
//! 2. the contact law on the touching pairs only, four at a time in SIMD
//!    lanes (`wide::f64x4`, safe code; the four disk and pair records loaded
//!    as 4 × 4 transposes, see `shuffle`), square roots and divisions
//!    included; those are taken one group of four ahead, so that their
//!    latency overlaps the law of the group before (which of the two the
//!    compiler schedules first otherwise depends on details of the code).
//!
//! In both passes the last pairs of a sub-chunk (fewer than four) are taken
//! one by one. The law itself is `contact_law::touching_pair`, the same
//! source for the lanes and the single pairs, so both give the bits of the
//! public scalar law (tested against `contact_force` and
//! `spring_increment`).
//!
//! ## Invariants
//! - Every pair's history is updated: touching pairs get their new normal,
//!   spring and touching bit, contacts that ended are cleared.
//! - The results go to a [`Sink`] per sub-chunk in a fixed order (the ended
//!   contacts, then the touching pairs, each in pair order), which is what
//!   makes the block sums deterministic.

use wide::{CmpLt, f64x4};

use super::pack::PackedDisk;
use super::shuffle::{compress, compress_lanes, select_signed, transpose};
use crate::contact_law::{ContactParams, ContactResult, PairMotion, geometry, touching_pair};
use crate::math::{Real, Vector};
use crate::pair_list::PairRecord;

/// Pairs per sub-chunk of the kernel passes (scratch stays in L1); a power
/// of two.
const SUB: usize = 128;

/// SIMD width of the contact law.
const LANES: usize = 4;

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

    /// The totals of two parts, `self` first.
    pub(crate) fn add(self, other: ForceTotals) -> ForceTotals {
        ForceTotals {
            contacts: self.contacts + other.contacts,
            normal_force_sum: self.normal_force_sum + other.normal_force_sum,
        }
    }
}

/// A cross pair's contribution at the last evaluation: the force on i and
/// the negated torques ρ_i f_t = −T_i and ρ_j f_t = −T_j (all zero unless
/// the pair touched).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct CrossResult {
    pub(crate) force: Vector,
    pub(crate) torque_i: Real,
    pub(crate) torque_j: Real,
}

/// One sub-chunk's pairs as pass 1 sorts them: the touching pairs (their
/// slots and |r|², structure of arrays) and, apart, the slots of the pairs
/// whose disks are apart. Only what pass 2 cannot reload from the disks is
/// kept: the separation and the radii are cheaper to recompute there than
/// to store and load.
struct Compacted {
    /// Slots of the touching pairs.
    touching: [u32; SUB],
    /// |r|² of the touching pairs (and [`LANES`] spare entries, which pass 2
    /// reads one group of four ahead of the last).
    touching_d2: [Real; SUB + LANES],
    /// Slots of the pairs whose disks are apart.
    apart: [u32; SUB],
}

impl Compacted {
    fn new() -> Compacted {
        Compacted {
            touching: [0; SUB],
            touching_d2: [0.0; SUB + LANES],
            apart: [0; SUB],
        }
    }
}

/// The separation r_ij = r_i − r_j − h k of the pair in `slot` of a
/// sub-chunk whose lattice vectors h k are `off` (k = 0 without `OFFSET`).
#[inline(always)]
fn separation<const OFFSET: bool>(
    bi: &PackedDisk,
    bj: &PackedDisk,
    off: &[Vector],
    slot: usize,
) -> Vector {
    if OFFSET {
        bi.pos() - bj.pos() - off[slot]
    } else {
        bi.pos() - bj.pos()
    }
}

/// What the contact law gives for one touching pair.
#[derive(Clone, Copy, Default)]
struct LaneOut {
    normal: Vector,
    xi: Real,
    xi_r: Real,
    fn_: Real,
    force: Vector,
    torque_i: Real,
    torque_j: Real,
}

/// The contact law for the [`LANES`] compacted touching pairs
/// `t..t + LANES` of `s`, one per lane, whose distances and inverse
/// distances are given ([`distances`]): the disks' and the pairs' records
/// are loaded as 4 × 4 transposes and handed to `contact_law::touching_pair`.
#[inline(always)]
fn touching_lanes<
    const DAMPED: bool,
    const FRICTION: bool,
    const HERTZ: bool,
    const OFFSET: bool,
>(
    p: &ContactParams,
    s: &Compacted,
    t: usize,
    (distance, inv_distance): (f64x4, f64x4),
    sub: &[PairRecord],
    meff: &[Real],
    rolling: &[Real],
    d: &[PackedDisk],
    off: &[Vector],
) -> [LaneOut; LANES] {
    #[inline(always)]
    fn gather(f: impl Fn(usize) -> Real) -> f64x4 {
        f64x4::new([f(0), f(1), f(2), f(3)])
    }
    let slots: [&PairRecord; LANES] = std::array::from_fn(|l| &sub[s.touching[t + l] as usize]);
    let bi: [&PackedDisk; LANES] = std::array::from_fn(|l| &d[slots[l].i as usize]);
    let bj: [&PackedDisk; LANES] = std::array::from_fn(|l| &d[slots[l].j() as usize]);
    // The separation and the radii are recomputed from the disks (as in
    // pass 1) rather than kept in the scratch.
    let [rx, ry, vx, vy] = differences::<OFFSET>(bi, bj, |l| off[s.touching[t + l] as usize]);
    let [ri, wi, dthi, _] = transpose(bi.map(|b| b.rotation));
    let [rj, wj, dthj, _] = transpose(bj.map(|b| b.rotation));
    let g = geometry(rx, ry, distance, inv_distance, ri, rj);
    let [was_touching, prev_nx, prev_ny, xi_prev] = transpose(slots.map(PairRecord::as_lanes));
    let motion = PairMotion {
        vx,
        vy,
        wi,
        wj,
        dthi,
        dthj,
    };
    let r: ContactResult<f64x4> = touching_pair::<_, DAMPED, FRICTION, HERTZ>(
        p,
        &g,
        &motion,
        (prev_nx, prev_ny),
        // A continuing contact adds the increment, a new one starts at 0
        // (the touching bit is the sign bit of the record's first lane).
        |inc| select_signed(was_touching, xi_prev + inc),
        |inc| {
            let prev = gather(|l| rolling[s.touching[t + l] as usize]);
            select_signed(was_touching, prev + inc)
        },
        || gather(|l| meff[s.touching[t + l] as usize]),
    );
    let arrays = [
        r.nx, r.ny, r.xi, r.fn_, r.fx, r.fy, r.torque_i, r.torque_j, r.xi_r,
    ]
    .map(f64x4::to_array);
    std::array::from_fn(|l| LaneOut {
        normal: Vector::new(arrays[0][l], arrays[1][l]),
        xi: arrays[2][l],
        fn_: arrays[3][l],
        force: Vector::new(arrays[4][l], arrays[5][l]),
        torque_i: arrays[6][l],
        torque_j: arrays[7][l],
        xi_r: arrays[8][l],
    })
}

/// The distances |r| = √(|r|²) of the compacted touching pairs `t..t + 4`
/// of `s` and their inverses 1/|r| (`t` may be the end: the spare entries
/// give harmless values that are not used).
#[inline(always)]
fn distances(s: &Compacted, t: usize) -> (f64x4, f64x4) {
    let distance = f64x4::new(std::array::from_fn(|l| s.touching_d2[t + l])).sqrt();
    (distance, f64x4::ONE / distance)
}

/// Where [`eval_pairs`] puts its results.
pub(crate) trait Sink {
    /// The contact of slot `k` ended since the last evaluation.
    fn ended(&mut self, k: usize);
    /// Slot `k`, disks i and j, touch with force `f` on i and the negated
    /// torques ρ_i f_t, ρ_j f_t (T_i = −ρ_i f_t and T_j = −ρ_j f_t;
    /// subtracting ρ f_t adds the same number as adding −ρ f_t).
    fn contact(&mut self, k: usize, i: usize, j: usize, f: Vector, ti: Real, tj: Real);
}

/// A block's internal pairs scatter into the block's forces and torques.
pub(crate) struct BlockSink<'a> {
    /// The block's first disk.
    pub(crate) base: usize,
    pub(crate) force: &'a mut [Vector],
    pub(crate) torque: &'a mut [Real],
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
/// touched at the last evaluation (the evaluator clears the buffer when the
/// list was rebuilt), so only touching pairs and contacts that ended are
/// written.
pub(crate) struct CrossSink<'a> {
    pub(crate) out: &'a mut [CrossResult],
}

impl Sink for CrossSink<'_> {
    #[inline(always)]
    fn ended(&mut self, k: usize) {
        self.out[k] = CrossResult::default();
    }

    #[inline(always)]
    fn contact(&mut self, k: usize, _: usize, _: usize, f: Vector, ti: Real, tj: Real) {
        self.out[k] = CrossResult {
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
pub(crate) fn eval_pairs<
    const DAMPED: bool,
    const FRICTION: bool,
    const HERTZ: bool,
    const OFFSET: bool,
>(
    slots: &mut [PairRecord],
    offsets: &[Vector],
    meff: &[Real],
    rolling: &mut [Real],
    d: &[PackedDisk],
    p: &ContactParams,
    mut sink: impl Sink,
) -> ForceTotals {
    let with_rolling = p.rolling.is_some();
    let mut totals = ForceTotals::default();
    let mut s = Compacted::new();
    for (c, sub) in slots.chunks_mut(SUB).enumerate() {
        let off = if OFFSET {
            &offsets[c * SUB..c * SUB + sub.len()]
        } else {
            &[]
        };
        let first = c * SUB;
        let (touching, apart) = sort_by_touch::<OFFSET>(&mut s, sub, off, d);
        for &k in &s.apart[..apart] {
            // Only contacts that just ended have history to reset; the
            // others are left clean (not written back to memory).
            let slot = &mut sub[k as usize];
            if slot.touching() {
                slot.clear();
                if with_rolling {
                    rolling[first + k as usize] = 0.0;
                }
                sink.ended(first + k as usize);
            }
        }
        totals.contacts += touching;
        // Pass 2: the touching pairs four at a time, the rest one by one.
        let quads = touching / LANES * LANES;
        // The distances and their inverses, the long chain that the law of
        // four pairs waits for, are taken one group ahead, so that they run
        // while the group before is evaluated.
        let mut ahead = distances(&s, 0);
        for t in (0..quads).step_by(LANES) {
            let now = ahead;
            ahead = distances(&s, t + LANES);
            let out = touching_lanes::<DAMPED, FRICTION, HERTZ, OFFSET>(
                p,
                &s,
                t,
                now,
                sub,
                &meff[first..],
                &rolling[first..],
                d,
                off,
            );
            for (l, o) in out.iter().enumerate() {
                let k = s.touching[t + l] as usize;
                if with_rolling {
                    rolling[first + k] = o.xi_r;
                }
                record_contact(&mut sub[k], first + k, o, &mut totals, &mut sink);
            }
        }
        for (&k, &d2) in s.touching[quads..touching]
            .iter()
            .zip(&s.touching_d2[quads..touching])
        {
            let k = k as usize;
            let meff = if DAMPED { meff[first + k] } else { 0.0 };
            let xi_r = if with_rolling {
                rolling[first + k]
            } else {
                0.0
            };
            let o = touching_single::<DAMPED, FRICTION, HERTZ, OFFSET>(
                p,
                &sub[k],
                k,
                d2,
                (meff, xi_r),
                d,
                off,
            );
            if with_rolling {
                rolling[first + k] = o.xi_r;
            }
            record_contact(&mut sub[k], first + k, &o, &mut totals, &mut sink);
        }
    }
    totals
}

/// Stores the law's result `o` for the touching pair `slot` (pair `k` of the
/// task) as its history, adds its f_n to `totals` and hands its force and
/// torques to `sink`.
#[inline(always)]
fn record_contact(
    slot: &mut PairRecord,
    k: usize,
    o: &LaneOut,
    totals: &mut ForceTotals,
    sink: &mut impl Sink,
) {
    slot.set_touching();
    slot.n_prev = o.normal;
    slot.xi = o.xi;
    totals.normal_force_sum += o.fn_;
    sink.contact(
        k,
        slot.i as usize,
        slot.j() as usize,
        o.force,
        o.torque_i,
        o.torque_j,
    );
}

/// Pass 1 of [`eval_pairs`] on the sub-chunk `sub` (lattice vectors `off`):
/// sorts its slots into `s`, touching and apart, each compacted in slot
/// order; returns how many of each.
#[inline(always)]
fn sort_by_touch<const OFFSET: bool>(
    s: &mut Compacted,
    sub: &[PairRecord],
    off: &[Vector],
    d: &[PackedDisk],
) -> (usize, usize) {
    let (mut touching, mut apart) = (0, 0);
    // Four pairs at a time in SIMD lanes, stored compacted with a lane
    // permute (the same arithmetic as pair by pair).
    let quads = sub.len() / LANES * LANES;
    for k in (0..quads).step_by(LANES) {
        let (d2, touch) = squared_separations::<OFFSET>(&sub[k..k + LANES], off, k, d);
        let n = touch.count_ones() as usize;
        let first = k as u32;
        s.touching[touching..touching + LANES]
            .copy_from_slice(&compress_lanes(touch).map(|l| first + l));
        s.touching_d2[touching..touching + LANES].copy_from_slice(&compress(d2, touch).to_array());
        s.apart[apart..apart + LANES].copy_from_slice(&compress_lanes(!touch).map(|l| first + l));
        touching += n;
        apart += LANES - n;
    }
    for (k, slot) in sub.iter().enumerate().skip(quads) {
        let (bi, bj) = (&d[slot.i as usize], &d[slot.j() as usize]);
        let r = separation::<OFFSET>(bi, bj, off, k);
        let d2 = r.length_squared();
        let sum = bi.radius() + bj.radius();
        let touch = d2 < sum * sum;
        // Every slot is written to both lists and only the count of the
        // list it belongs to advances (a branch here mispredicts). The
        // counts are at most k < SUB, so the masks only prove the indices
        // in bounds.
        let next_touching = touching & (SUB - 1);
        s.touching[next_touching] = k as u32;
        s.touching_d2[next_touching] = d2;
        touching += touch as usize;
        s.apart[apart & (SUB - 1)] = k as u32;
        apart += !touch as usize;
    }
    (touching, apart)
}

/// The contact law for the touching pair `slot` in slot `k` (|r|² = `d2`,
/// effective mass `meff`, read only with `DAMPED`, and rolling spring
/// `xi_r`, read only with rolling resistance), alone: the arithmetic of one
/// lane of [`touching_lanes`].
#[inline(always)]
fn touching_single<
    const DAMPED: bool,
    const FRICTION: bool,
    const HERTZ: bool,
    const OFFSET: bool,
>(
    p: &ContactParams,
    slot: &PairRecord,
    k: usize,
    d2: Real,
    (meff, xi_r_prev): (Real, Real),
    d: &[PackedDisk],
    off: &[Vector],
) -> LaneOut {
    let distance = d2.sqrt();
    let (bi, bj) = (&d[slot.i as usize], &d[slot.j() as usize]);
    let r = separation::<OFFSET>(bi, bj, off, k);
    let v = bi.vel() - bj.vel();
    let g = geometry(r.x, r.y, distance, 1.0 / distance, bi.radius(), bj.radius());
    let motion = PairMotion {
        vx: v.x,
        vy: v.y,
        wi: bi.omega(),
        wj: bj.omega(),
        dthi: bi.dtheta(),
        dthj: bj.dtheta(),
    };
    let (touching, xi_prev) = (slot.touching(), slot.xi);
    let o: ContactResult<Real> = touching_pair::<_, DAMPED, FRICTION, HERTZ>(
        p,
        &g,
        &motion,
        (slot.n_prev.x, slot.n_prev.y),
        |inc| if touching { xi_prev + inc } else { 0.0 },
        |inc| if touching { xi_r_prev + inc } else { 0.0 },
        || meff,
    );
    LaneOut {
        normal: Vector::new(o.nx, o.ny),
        xi: o.xi,
        xi_r: o.xi_r,
        fn_: o.fn_,
        force: Vector::new(o.fx, o.fy),
        torque_i: o.torque_i,
        torque_j: o.torque_j,
    }
}

/// |r_ij|² of the four pairs `quad` (slots `k..k + LANES` of a sub-chunk
/// whose lattice vectors are `off`), with the operations of
/// [`separation`] and `length_squared`, and the mask of those that touch
/// (bit l: |r|² < (R_i + R_j)²).
#[inline(always)]
fn squared_separations<const OFFSET: bool>(
    quad: &[PairRecord],
    off: &[Vector],
    k: usize,
    d: &[PackedDisk],
) -> (f64x4, usize) {
    let pair: [&PairRecord; LANES] = std::array::from_fn(|l| &quad[l]);
    let bi = pair.map(|p| &d[p.i as usize]);
    let bj = pair.map(|p| &d[p.j() as usize]);
    let [rx, ry, _, _] = differences::<OFFSET>(bi, bj, |l| off[k + l]);
    // (R, ω, Δθ, 0)_i + (…)_j added whole, as in `differences`.
    let sums: [[Real; 4]; LANES] = std::array::from_fn(|l| {
        (f64x4::new(bi[l].rotation) + f64x4::new(bj[l].rotation)).to_array()
    });
    let [sum, _, _, _] = transpose(sums);
    let d2 = rx * rx + ry * ry;
    (d2, d2.cmp_lt(sum * sum).move_mask() as usize)
}

/// The lanes (r_x, r_y, v_x, v_y) of four pairs: r_ij = r_i − r_j − h k
/// with the operations of [`separation`] (lattice vector h k of lane l:
/// `offset(l)`, used only with `OFFSET`) and v_ij = v_i − v_j. The rows
/// (x, y, v_x, v_y)_i − (…)_j are subtracted whole, then transposed
/// (written field by field, the compiler gathered the fields one by one).
#[inline(always)]
fn differences<const OFFSET: bool>(
    bi: [&PackedDisk; LANES],
    bj: [&PackedDisk; LANES],
    offset: impl Fn(usize) -> Vector,
) -> [f64x4; 4] {
    let rows: [[Real; 4]; LANES] = std::array::from_fn(|l| {
        let r = f64x4::new(bi[l].translation) - f64x4::new(bj[l].translation);
        if OFFSET {
            let o = offset(l);
            (r - f64x4::new([o.x, o.y, 0.0, 0.0])).to_array()
        } else {
            r.to_array()
        }
    });
    transpose(rows)
}
