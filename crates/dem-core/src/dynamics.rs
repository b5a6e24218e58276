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

use crate::math::Real;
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

fn half_kick(sys: &mut System, dt: Real, drag: Real) {
    let p = sys.particles_mut().view_mut();
    let h = 0.5 * dt;
    for i in 0..p.vel.len() {
        p.vel[i] += h * (p.force[i] / p.mass[i] - drag * p.vel[i]);
        p.omega[i] += h * (p.torque[i] / p.inertia[i] - drag * p.omega[i]);
    }
}

impl System {
    /// Advances the system by `steps` damped velocity-Verlet steps.
    /// Forces must have been evaluated at the current state (call
    /// [`System::compute_forces`] once before the first call).
    pub fn run_dynamics(&mut self, params: &DynamicsParams, steps: usize) -> Result<(), CoreError> {
        params.validate()?;
        for _ in 0..steps {
            self.dynamics_step(params)?;
        }
        Ok(())
    }

    fn dynamics_step(&mut self, params: &DynamicsParams) -> Result<(), CoreError> {
        let dt = params.dt;
        half_kick(self, dt, params.drag);
        {
            let p = self.particles_mut().view_mut();
            for i in 0..p.pos.len() {
                p.pos[i] += dt * p.vel[i];
                p.theta[i] += dt * p.omega[i];
            }
        }
        self.compute_forces(params.dashpots)?;
        half_kick(self, dt, params.drag);
        Ok(())
    }
}
