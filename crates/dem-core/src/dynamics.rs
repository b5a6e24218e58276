//! Damped dynamics: velocity Verlet for translations and rotations.
//!
//! One step of length Δt (forces F, T known at the start):
//!
//! v ← v + ½Δt (F/m − c v),  ω ← ω + ½Δt (T/I − c ω),
//! r ← r + Δt v,  θ ← θ + Δt ω,
//! new F, T (dashpots with the half-step velocities, as LAMMPS does),
//! v ← v + ½Δt (F/m − c v),  ω ← ω + ½Δt (T/I − c ω),
//!
//! with c the global viscous drag rate (force −c m v, torque −c I ω).
//! For stability Δt ≲ 0.1 √(m_min/k_n).

use serde::{Deserialize, Serialize};

use rayon::prelude::*;

use crate::math::{Real, Vector};
use crate::{CoreError, Dashpots, System};

/// Settings of the damped velocity-Verlet integrator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DynamicsParams {
    /// Time step Δt. Default 0.05 (LAMMPS reference runs).
    pub dt: Real,
    /// Global viscous drag rate c (force −c m v). Default 0.
    pub drag: Real,
    /// Whether contact dashpots act. Default on.
    pub dashpots: Dashpots,
}

impl Default for DynamicsParams {
    fn default() -> Self {
        DynamicsParams {
            dt: 0.05,
            drag: 0.0,
            dashpots: Dashpots::On,
        }
    }
}

impl DynamicsParams {
    /// Checks Δt > 0 and c ≥ 0.
    pub fn validate(&self) -> Result<(), CoreError> {
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(CoreError::InvalidParameter {
                name: "dt",
                value: self.dt,
                reason: "must be positive and finite",
            });
        }
        if !(self.drag.is_finite() && self.drag >= 0.0) {
            return Err(CoreError::InvalidParameter {
                name: "drag",
                value: self.drag,
                reason: "must be non-negative and finite",
            });
        }
        Ok(())
    }
}

/// Disks per parallel chunk of the integrator loops (element-wise updates,
/// so the chunking does not change any result).
const CHUNK: usize = 2048;

/// Which updates one pass over the disks applies, in this order.
#[derive(Clone, Copy)]
struct Pass {
    /// Half kicks (0, 1 or 2: the closing kick of one step and the opening
    /// kick of the next use the same forces).
    kicks: u8,
    /// Whether the drift follows.
    drift: bool,
}

/// Chunk index with (velocities, ω) and (positions, θ) of the chunk.
type ChunkRefs<'a> = (
    usize,
    (
        (&'a mut [Vector], &'a mut [Real]),
        (&'a mut [Vector], &'a mut [Real]),
    ),
);

/// The velocity (or ω) after `kicks` half kicks x ← x + h (a − c x).
#[inline(always)]
fn kick<T>(mut x: T, a: T, h: Real, drag: Real, kicks: u8) -> T
where
    T: Copy + std::ops::Add<Output = T> + std::ops::Sub<Output = T>,
    Real: std::ops::Mul<T, Output = T>,
{
    for _ in 0..kicks {
        x = x + h * (a - drag * x);
    }
    x
}

/// One chunk: `KICKS` half kicks and, with `DRIFT`, the
/// drift, written as straight loops over the arrays (one for the
/// translations, one for the rotations) so that they vectorise.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn chunk_pass<const KICKS: u8, const DRIFT: bool>(
    h: Real,
    dt: Real,
    drag: Real,
    (vel, pos, force, mass): (&mut [Vector], &mut [Vector], &[Vector], &[Real]),
    (omega, theta, torque, inertia): (&mut [Real], &mut [Real], &[Real], &[Real]),
) {
    let n = vel.len();
    let (pos, force, mass) = (&mut pos[..n], &force[..n], &mass[..n]);
    for k in 0..n {
        let v = kick(vel[k], force[k] / mass[k], h, drag, KICKS);
        vel[k] = v;
        if DRIFT {
            pos[k] += dt * v;
        }
    }
    let n = omega.len();
    let (theta, torque, inertia) = (&mut theta[..n], &torque[..n], &inertia[..n]);
    for k in 0..n {
        let w = kick(omega[k], torque[k] / inertia[k], h, drag, KICKS);
        omega[k] = w;
        if DRIFT {
            theta[k] += dt * w;
        }
    }
}

/// One fused pass of half kicks v ← v + ½Δt (F/m − c v) (and likewise ω)
/// and an optional drift r ← r + Δt v, θ ← θ + Δt ω, in parallel chunks.
fn integrate(sys: &mut System, dt: Real, drag: Real, pass: Pass) {
    match (pass.kicks, pass.drift) {
        (1, true) => integrate_pass::<1, true>(sys, dt, drag),
        (1, false) => integrate_pass::<1, false>(sys, dt, drag),
        (2, true) => integrate_pass::<2, true>(sys, dt, drag),
        (2, false) => integrate_pass::<2, false>(sys, dt, drag),
        (kicks, drift) => unreachable!("pass of {kicks} kicks, drift {drift}"),
    }
}

fn integrate_pass<const KICKS: u8, const DRIFT: bool>(sys: &mut System, dt: Real, drag: Real) {
    let p = sys.particles_mut().view_mut();
    let h = 0.5 * dt;
    let (force, torque, mass, inertia) = (p.force, p.torque, p.mass, p.inertia);
    let chunk = |(c, ((vel, omega), (pos, theta))): ChunkRefs| {
        let range = c * CHUNK..c * CHUNK + vel.len();
        chunk_pass::<KICKS, DRIFT>(
            h,
            dt,
            drag,
            (vel, pos, &force[range.clone()], &mass[range.clone()]),
            (omega, theta, &torque[range.clone()], &inertia[range]),
        );
    };
    if rayon::current_num_threads() == 1 {
        p.vel
            .chunks_mut(CHUNK)
            .zip(p.omega.chunks_mut(CHUNK))
            .zip(p.pos.chunks_mut(CHUNK).zip(p.theta.chunks_mut(CHUNK)))
            .enumerate()
            .for_each(chunk);
    } else {
        p.vel
            .par_chunks_mut(CHUNK)
            .zip(p.omega.par_chunks_mut(CHUNK))
            .zip(
                p.pos
                    .par_chunks_mut(CHUNK)
                    .zip(p.theta.par_chunks_mut(CHUNK)),
            )
            .enumerate()
            .for_each(chunk);
    }
}

impl System {
    /// Advances the system by `steps` damped velocity-Verlet steps.
    /// Forces must have been evaluated at the current state (call
    /// [`System::compute_forces`] once before the first call).
    ///
    /// The closing half kick of a step and the opening half kick and drift
    /// of the next are applied in one pass over the disks; the arithmetic is
    /// that of separate passes.
    pub fn run_dynamics(&mut self, params: &DynamicsParams, steps: usize) -> Result<(), CoreError> {
        params.validate()?;
        let (dt, drag) = (params.dt, params.drag);
        for step in 0..steps {
            if step == 0 {
                integrate(
                    self,
                    dt,
                    drag,
                    Pass {
                        kicks: 1,
                        drift: true,
                    },
                );
            }
            self.compute_forces(params.dashpots)?;
            let last = step + 1 == steps;
            integrate(
                self,
                dt,
                drag,
                Pass {
                    kicks: if last { 1 } else { 2 },
                    drift: !last,
                },
            );
        }
        Ok(())
    }
}
