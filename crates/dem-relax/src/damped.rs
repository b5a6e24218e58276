//! Damped dynamics as a relaxer, for cross-checks of FIRE.
//!
//! Velocity Verlet with a global viscous drag c (force −c m v, torque
//! −c I ω) and, optionally, the contact dashpots; the criterion is checked
//! every `check_every` steps on the elastic forces at rest.

use dem_core::{Dashpots, DynamicsParams, Real, System};
use serde::{Deserialize, Serialize};

use crate::criterion::Residuals;
use crate::criterion::StopReason;
use crate::error::RelaxError;
use crate::report::RelaxReport;

/// Parameters of the damped-dynamics relaxer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DampedParams {
    /// Convergence tolerance (as FIRE's). Default 1e-8.
    pub tolerance: Real,
    /// Step budget. Default 10 000 000.
    pub max_iterations: usize,
    /// Time step. Default 0.1.
    pub dt: Real,
    /// Viscous drag rate c. Default 0.2.
    pub drag: Real,
    /// Whether contact dashpots act during the dynamics. Default off.
    pub dashpots: Dashpots,
    /// Steps between convergence checks. Default 10.
    pub check_every: usize,
}

impl Default for DampedParams {
    fn default() -> Self {
        DampedParams {
            tolerance: 1e-8,
            max_iterations: 10_000_000,
            dt: 0.1,
            drag: 0.2,
            dashpots: Dashpots::Off,
            check_every: 10,
        }
    }
}

/// Damped dynamics until force balance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct DampedDynamics {
    /// Its parameters.
    pub params: DampedParams,
}

impl DampedDynamics {
    /// Relaxes `sys` to the criterion, leaving it at rest.
    pub fn relax(&self, sys: &mut System) -> Result<RelaxReport, RelaxError> {
        let p = &self.params;
        if !(p.tolerance.is_finite() && p.tolerance > 0.0) {
            return Err(RelaxError::InvalidParameter {
                name: "tolerance",
                value: p.tolerance,
                reason: "must be positive",
            });
        }
        let dynamics = DynamicsParams {
            dt: p.dt,
            drag: p.drag,
            dashpots: p.dashpots,
        };
        dynamics.validate()?;
        let builds = sys.neighbors().builds();
        sys.particles_mut().stop();
        let mut totals = sys.compute_forces(Dashpots::Off)?;
        let mut iterations = 0;
        let check = p.check_every.max(1);
        let floor = crate::criterion::effective_floor(sys, 1e-14);
        loop {
            let residuals = Residuals::of(sys, &totals);
            let reason = residuals
                .criterion(p.tolerance, floor)
                .or((iterations >= p.max_iterations).then_some(StopReason::IterationBudget));
            if let Some(reason) = reason {
                sys.particles_mut().stop();
                let report = RelaxReport {
                    iterations,
                    residuals,
                    tolerance: p.tolerance,
                    reason,
                    restarts: 0,
                    rebuilds: sys.neighbors().builds() - builds,
                };
                return if reason == StopReason::IterationBudget {
                    Err(RelaxError::NotConverged { report })
                } else {
                    Ok(report)
                };
            }
            if p.dashpots == Dashpots::On {
                sys.compute_forces(Dashpots::On)?;
            }
            sys.run_dynamics(&dynamics, check)?;
            iterations += check;
            // Elastic forces at the current positions: the check is made at rest.
            totals = sys.compute_forces(Dashpots::Off)?;
        }
    }
}
