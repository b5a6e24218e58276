//! Deterministic force evaluation.
//!
//! Every pair is evaluated by one kernel. With one thread the kernel's
//! results are scattered straight into the per-disk sums in pair order; with
//! more threads they go to a per-pair buffer that is then gathered per disk,
//! again in pair order. Both paths add the same numbers in the same order,
//! so forces are bit-identical for any number of threads.

use rayon::prelude::*;

use crate::Particles;
use crate::contact_law::{
    ContactGeometry, ContactParams, contact_force, contact_velocities, effective_mass,
    spring_increment,
};
use crate::math::{Real, Vector};
use crate::neighbors::{NeighborList, PairSlot, decode_gather};

/// Per-pair result: force on i and the torques on i and j.
#[derive(Clone, Copy, Default)]
struct PairResult {
    normal_force: Real,
    force: Vector,
    torque_i: Real,
    torque_j: Real,
}

/// Read-only per-disk data the kernel needs.
struct Inputs<'a> {
    vel: &'a [Vector],
    omega: &'a [Real],
    theta: &'a [Real],
    theta_ref: &'a [Real],
    radius: &'a [Real],
    mass: &'a [Real],
}

/// Pair separation, distance and inverse distance, computed in a branch-free
/// first pass so that the square roots and divisions of many pairs overlap
/// instead of forming one long dependency chain per pair.
#[derive(Clone, Copy, Default)]
struct Separation {
    r: Vector,
    distance: Real,
    inv_distance: Real,
}

fn separations(pairs: &[PairSlot], pos: &[Vector], out: &mut [Separation]) {
    for (slot, sep) in pairs.iter().zip(out.iter_mut()) {
        let r = pos[slot.i as usize] - pos[slot.j as usize] - slot.offset;
        let distance = r.length_squared().sqrt();
        *sep = Separation {
            r,
            distance,
            inv_distance: 1.0 / distance,
        };
    }
}

#[inline(always)]
fn pair_kernel(
    slot: &mut PairSlot,
    sep: &Separation,
    d: &Inputs,
    p: &ContactParams,
    damped: bool,
) -> Option<PairResult> {
    let (i, j) = (slot.i as usize, slot.j as usize);
    let geometry = ContactGeometry::from_distance(
        sep.r,
        sep.distance,
        sep.inv_distance,
        d.radius[i],
        d.radius[j],
    );
    let Some(g) = geometry else {
        if slot.touching {
            slot.touching = false;
            slot.xi = 0.0;
        }
        return None;
    };
    if slot.touching {
        slot.xi += spring_increment(
            &g,
            slot.n_prev,
            d.theta[i] - d.theta_ref[i],
            d.theta[j] - d.theta_ref[j],
        );
    } else {
        slot.touching = true;
        slot.xi = 0.0;
    }
    slot.n_prev = g.normal;
    let (vn, vt, meff) = if damped {
        let (vn, vt) = contact_velocities(&g, d.vel[i] - d.vel[j], d.omega[i], d.omega[j]);
        (vn, vt, effective_mass(d.mass[i], d.mass[j]))
    } else {
        (0.0, 0.0, 0.0)
    };
    let f = contact_force(p, &g, vn, vt, meff, &mut slot.xi);
    Some(PairResult {
        normal_force: f.fn_,
        force: f.vector(&g),
        torque_i: -g.lever_i * f.ft,
        torque_j: -g.lever_j * f.ft,
    })
}

/// Pairs per chunk. Chunking is fixed, independent of the thread count, so
/// that chunk-wise sums are reduced in the same order on any pool.
const PAIR_CHUNK: usize = 2048;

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

/// Evaluates one chunk of pairs, handing each result to `sink`.
fn evaluate_chunk(
    slots: &mut [PairSlot],
    pos: &[Vector],
    inputs: &Inputs,
    params: &ContactParams,
    damped: bool,
    seps: &mut [Separation],
    mut sink: impl FnMut(usize, &PairSlot, Option<PairResult>),
) -> ForceTotals {
    let seps = &mut seps[..slots.len()];
    separations(slots, pos, seps);
    let mut totals = ForceTotals::default();
    for (k, (slot, sep)) in slots.iter_mut().zip(seps.iter()).enumerate() {
        let res = pair_kernel(slot, sep, inputs, params, damped);
        if let Some(r) = &res {
            totals.contacts += 1;
            totals.normal_force_sum += r.normal_force;
        }
        sink(k, slot, res);
    }
    totals
}

/// Evaluates all contact forces and torques into `particles`, updating the
/// contact history. The list must be up to date.
pub(crate) fn evaluate(
    list: &mut NeighborList,
    particles: &mut Particles,
    params: &ContactParams,
) -> ForceTotals {
    let damped = params.gamma_n != 0.0 || params.gamma_t != 0.0;
    let theta_ref = std::mem::take(&mut list.theta_ref);
    let totals;
    {
        let ((pos, vel, omega, theta, radius, mass), (force, torque)) = particles.kernel_views();
        let inputs = Inputs {
            vel,
            omega,
            theta,
            theta_ref: &theta_ref,
            radius,
            mass,
        };
        if rayon::current_num_threads() == 1 {
            force.fill(Vector::ZERO);
            torque.fill(0.0);
            let mut seps = vec![Separation::default(); PAIR_CHUNK];
            let mut sum = ForceTotals::default();
            for slots in list.pairs_mut().chunks_mut(PAIR_CHUNK) {
                let t = evaluate_chunk(
                    slots,
                    pos,
                    &inputs,
                    params,
                    damped,
                    &mut seps,
                    |_, slot, res| {
                        if let Some(res) = res {
                            let (i, j) = (slot.i as usize, slot.j as usize);
                            force[i] += res.force;
                            force[j] -= res.force;
                            torque[i] += res.torque_i;
                            torque[j] += res.torque_j;
                        }
                    },
                );
                sum = sum.add(t);
            }
            totals = sum;
        } else {
            let mut buffer = vec![None; list.pairs().len()];
            let partials: Vec<ForceTotals> = list
                .pairs_mut()
                .par_chunks_mut(PAIR_CHUNK)
                .zip(buffer.par_chunks_mut(PAIR_CHUNK))
                .map(|(slots, out)| {
                    let mut seps = vec![Separation::default(); PAIR_CHUNK];
                    evaluate_chunk(
                        slots,
                        pos,
                        &inputs,
                        params,
                        damped,
                        &mut seps,
                        |k, _, res| {
                            out[k] = res;
                        },
                    )
                })
                .collect();
            totals = partials
                .into_iter()
                .fold(ForceTotals::default(), ForceTotals::add);
            let (start, gather) = list.gather_lists();
            force
                .par_iter_mut()
                .with_min_len(2048)
                .zip(torque.par_iter_mut())
                .enumerate()
                .for_each(|(a, (f, t))| {
                    let mut fa = Vector::ZERO;
                    let mut ta = 0.0;
                    for &entry in &gather[start[a] as usize..start[a + 1] as usize] {
                        let (k, is_j) = decode_gather(entry);
                        if let Some(res) = &buffer[k] {
                            if is_j {
                                fa -= res.force;
                                ta += res.torque_j;
                            } else {
                                fa += res.force;
                                ta += res.torque_i;
                            }
                        }
                    }
                    *f = fa;
                    *t = ta;
                });
        }
    }
    let mut theta_ref = theta_ref;
    theta_ref.copy_from_slice(particles.angles());
    list.theta_ref = theta_ref;
    totals
}
