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

use crate::error::CoreError;
use crate::forces::DiskUpdate;
use crate::math::Real;
use crate::particles::ParticlesMut;
use crate::reduce::runs_serially;
use crate::system::{Dashpots, System};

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

/// Disks per parallel chunk of the standalone integrator pass
/// (element-wise updates, so the chunking does not change any result).
const CHUNK: usize = 4096;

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

/// `KICKS` half kicks v ← v + ½Δt (F/m − c v) (and likewise ω) and, with
/// `DRIFT`, the drift r ← r + Δt v, θ ← θ + Δt ω of one chunk, written as
/// straight loops over the arrays (one for the translations, one for the
/// rotations) so that they vectorise.
#[inline(always)]
fn chunk_pass<const KICKS: u8, const DRIFT: bool>(dt: Real, drag: Real, q: &mut ParticlesMut<'_>) {
    let h = 0.5 * dt;
    let n = q.len();
    let (vel, pos, force, mass) = (
        &mut q.vel[..n],
        &mut q.pos[..n],
        &q.force[..n],
        &q.mass[..n],
    );
    for k in 0..n {
        let v = kick(vel[k], force[k] / mass[k], h, drag, KICKS);
        vel[k] = v;
        if DRIFT {
            pos[k] += dt * v;
        }
    }
    let (omega, theta, torque, inertia) = (
        &mut q.omega[..n],
        &mut q.theta[..n],
        &q.torque[..n],
        &q.inertia[..n],
    );
    for k in 0..n {
        let w = kick(omega[k], torque[k] / inertia[k], h, drag, KICKS);
        omega[k] = w;
        if DRIFT {
            theta[k] += dt * w;
        }
    }
}

/// The closing half kick of the last step, alone (no evaluation follows).
fn closing_kick(sys: &mut System, dt: Real, drag: Real) {
    let n = sys.particles().len();
    let chunks = sys.particles_mut().view_mut().into_chunks(CHUNK);
    let pass = |mut q: ParticlesMut<'_>| chunk_pass::<1, false>(dt, drag, &mut q);
    if runs_serially(n) {
        chunks.into_iter().for_each(pass);
    } else {
        chunks.into_par_iter().for_each(pass);
    }
}

impl System {
    /// Advances the system by `steps` damped velocity-Verlet steps.
    /// Forces must have been evaluated at the current state (call
    /// [`System::compute_forces`] once before the first call).
    ///
    /// The closing half kick of a step and the opening half kick and drift
    /// of the next are applied in one pass over the disks, inside the packing
    /// pass of the next force evaluation; the arithmetic is that of separate
    /// passes.
    pub fn run_dynamics(&mut self, params: &DynamicsParams, steps: usize) -> Result<(), CoreError> {
        params.validate()?;
        let (dt, drag, dashpots) = (params.dt, params.drag, params.dashpots);
        // The kicks and drift before each evaluation run inside its packing
        // pass.
        let opening = move |_: usize, q: &mut ParticlesMut<'_>| chunk_pass::<1, true>(dt, drag, q);
        let between = move |_: usize, q: &mut ParticlesMut<'_>| chunk_pass::<2, true>(dt, drag, q);
        for step in 0..steps {
            let update: &DiskUpdate<'_> = if step == 0 { &opening } else { &between };
            self.update_and_compute_forces(Some(update), dashpots)?;
        }
        if steps > 0 {
            closing_kick(self, dt, drag);
        }
        Ok(())
    }
}
