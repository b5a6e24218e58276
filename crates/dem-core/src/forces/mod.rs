//! Deterministic force evaluation.
//!
//! The disks are cut into fixed blocks of `pair_list::BLOCK` consecutive
//! indices (a constant, independent of the thread count), and the pair list
//! orders its pairs as [internal pairs of block 0][internal pairs of block
//! 1]…[cross pairs], each group sorted by (i, j, k) (see `pair_list`). An
//! evaluation ([`Evaluator::evaluate`]) is
//!
//! 0. the packing pass (`pack`): the integrator's update, the
//!    displacement test of the Verlet list (and a rebuild if it fails), and
//!    the disks packed for the kernel, one cache line each;
//! 1. the kernel (`kernel`): every block's internal pairs are evaluated by
//!    one task that zeroes the block's forces and torques and scatters into
//!    them directly, in pair order; the cross pairs are evaluated in fixed
//!    chunks into a persistent per-pair buffer, whose entry is zero unless
//!    the pair touches (only touching pairs and contacts that ended are
//!    written). All these tasks are independent and run in parallel; each
//!    block is listed with the cross chunks that start in it, so that the
//!    thread that packs a block's disks mostly also evaluates its pairs
//!    (see `schedule`);
//! 2. the gather: per block, the cross contributions of its disks are added
//!    in cross-pair order.
//!
//! ## Invariants
//! - One thread runs exactly the same tasks in the same order as several,
//!   so every disk receives the same numbers in the same order on any pool
//!   and the forces are bit-identical for any number of threads; the totals
//!   are reduced task by task in task order.
//! - The kernel performs the IEEE operations of the public scalar law in
//!   the same order (`contact_law` writes them once for both), so its forces
//!   and springs are the scalar law's, bit for bit.
//! - The evaluator's workspace is scratch but for one fact: a cross pair's
//!   buffer entry is zero unless the pair touched at the last evaluation of
//!   the same list build (the buffer is cleared when the list was rebuilt).

mod kernel;
mod pack;
mod shuffle;

use dem_box::Cell;

use crate::contact_law::{ContactLaw, ContactParams};
use crate::error::CoreError;
use crate::math::{Real, Vector};
use crate::neighbors::NeighborList;
use crate::pair_list::{BLOCK, Layout, PairRecord};
use crate::particles::Particles;
use crate::reduce::runs_serially;
use crate::schedule::run_tasks;
use kernel::{BlockSink, CrossResult, CrossSink, eval_pairs};
use pack::{PackedDisk, prepare};

pub use kernel::ForceTotals;
pub use pack::DiskUpdate;

/// Cross pairs per parallel task.
const CROSS_CHUNK: usize = 1024;

/// The force evaluator and its workspace. Everything here is scratch of the
/// current evaluation except the cross-pair buffer's zeros (see the module
/// docs), so a system owns one evaluator beside its list and a copy of the
/// system may copy it or start from an empty one.
#[derive(Debug, Clone, Default)]
pub(crate) struct Evaluator {
    /// The disks packed for the kernel, one per disk.
    disks: Vec<PackedDisk>,
    /// Per cross pair, its contribution at the last evaluation.
    cross: Vec<CrossResult>,
    /// The list build whose cross pairs `cross` holds (`None`: none yet).
    cross_build: Option<u64>,
}

/// One independent unit of phase 1.
enum Task<'a> {
    /// Internal pairs of the block whose first disk is `base`, scattered
    /// into the block's forces and torques.
    Block {
        base: usize,
        slots: &'a mut [PairRecord],
        meff: &'a [Real],
        rolling: &'a mut [Real],
        force: &'a mut [Vector],
        torque: &'a mut [Real],
    },
    /// A chunk of cross pairs with their lattice vectors, written to the
    /// per-pair buffer.
    Cross {
        slots: &'a mut [PairRecord],
        offsets: &'a [Vector],
        meff: &'a [Real],
        rolling: &'a mut [Real],
        out: &'a mut [CrossResult],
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

fn run_task<const DAMPED: bool, const FRICTION: bool, const HERTZ: bool>(
    task: Task,
    d: &[PackedDisk],
    p: &ContactParams,
) -> ForceTotals {
    match task {
        Task::Block {
            base,
            slots,
            meff,
            rolling,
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
            eval_pairs::<DAMPED, FRICTION, HERTZ, false>(slots, &[], meff, rolling, d, p, sink)
        }
        Task::Cross {
            slots,
            offsets,
            meff,
            rolling,
            out,
        } => eval_pairs::<DAMPED, FRICTION, HERTZ, true>(
            slots,
            offsets,
            meff,
            rolling,
            d,
            p,
            CrossSink { out },
        ),
    }
}

impl Evaluator {
    /// Applies `update` to the disks, rebuilds the list if needed, and
    /// evaluates all contact forces and torques into `particles`, updating
    /// the contact history.
    pub(crate) fn evaluate(
        &mut self,
        list: &mut NeighborList,
        cell: &Cell,
        particles: &mut Particles,
        params: &ContactParams,
        update: Option<&DiskUpdate<'_>>,
    ) -> Result<ForceTotals, CoreError> {
        prepare(list, &mut self.disks, cell, particles, update)?;
        if self.cross_build != Some(list.builds()) {
            // The cross pairs of another build: their entries are not zero
            // where these pairs do not touch.
            self.cross.clear();
            self.cross_build = Some(list.builds());
        }
        let damped = params.gamma_n != 0.0 || params.gamma_t != 0.0;
        let (force, torque) = particles.forces_mut();
        let n = force.len();
        let serial = runs_serially(n);
        let pairs = list.pairs_mut().for_kernel();
        let layout = pairs.layout;
        debug_assert_eq!(layout.blocks(), n.div_ceil(BLOCK));
        debug_assert_eq!(self.disks.len(), n);
        self.cross.resize(pairs.cross.len(), CrossResult::default());
        let results = &mut self.cross;

        // Phase 1: internal pairs per block and cross chunks, independent tasks.
        let totals = {
            let inputs: &[PackedDisk] = &self.disks;
            let mut tasks =
                Vec::with_capacity(pairs.blocks.len() + results.len().div_ceil(CROSS_CHUNK));
            for (((b, f), t), block) in force
                .chunks_mut(BLOCK)
                .enumerate()
                .zip(torque.chunks_mut(BLOCK))
                .zip(pairs.blocks)
            {
                tasks.push(Task::Block {
                    base: b * BLOCK,
                    slots: block.records,
                    meff: block.masses,
                    rolling: block.rolling,
                    force: f,
                    torque: t,
                });
            }
            for ((((slots, offsets), meff), rolling), out) in pairs
                .cross
                .chunks_mut(CROSS_CHUNK)
                .zip(pairs.cross_offsets.chunks(CROSS_CHUNK))
                .zip(pairs.cross_masses.chunks(CROSS_CHUNK))
                .zip(pairs.cross_rolling.chunks_mut(CROSS_CHUNK))
                .zip(results.chunks_mut(CROSS_CHUNK))
            {
                tasks.push(Task::Cross {
                    slots,
                    offsets,
                    meff,
                    rolling,
                    out,
                });
            }
            let friction = !params.is_frictionless();
            let hertz = params.law == ContactLaw::HertzMindlin;
            // One monomorphised kernel per combination: the law's branches
            // are decided here, once, not per contact.
            let run = |task| match (damped, friction, hertz) {
                (true, true, false) => run_task::<true, true, false>(task, inputs, params),
                (true, false, false) => run_task::<true, false, false>(task, inputs, params),
                (false, true, false) => run_task::<false, true, false>(task, inputs, params),
                (false, false, false) => run_task::<false, false, false>(task, inputs, params),
                (true, true, true) => run_task::<true, true, true>(task, inputs, params),
                (true, false, true) => run_task::<true, false, true>(task, inputs, params),
                (false, true, true) => run_task::<false, true, true>(task, inputs, params),
                (false, false, true) => run_task::<false, false, true>(task, inputs, params),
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
        let results: &[CrossResult] = results;
        let gather = |(b, (f, t))| gather_block(b, f, t, layout, results);
        let blocks: Vec<_> = force
            .chunks_mut(BLOCK)
            .zip(torque.chunks_mut(BLOCK))
            .enumerate()
            .collect();
        run_tasks(serial, blocks, |_| 1, gather);
        Ok(totals)
    }
}

/// Adds the cross contributions of block `b` to its forces `f` and torques
/// `t`, in cross-pair order.
fn gather_block(
    b: usize,
    f: &mut [Vector],
    t: &mut [Real],
    layout: &Layout,
    results: &[CrossResult],
) {
    let base = b * BLOCK;
    for e in layout.gather(b) {
        let a = e.disk - base;
        let res = &results[e.cross];
        if e.as_j {
            f[a] -= res.force;
            t[a] -= res.torque_j;
        } else {
            f[a] += res.force;
            t[a] -= res.torque_i;
        }
    }
}
