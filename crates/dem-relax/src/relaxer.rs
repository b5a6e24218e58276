//! [`Relaxer`]: the one interface of everything that brings a system to
//! force balance (the quasi-static steps take any).

use crate::damped::DampedDynamics;
use crate::error::RelaxError;
use crate::fire::Fire;
use crate::report::RelaxReport;
use dem_core::System;

/// Anything that brings a system to force balance.
pub trait Relaxer {
    /// Relaxes `sys` in place, leaving it at rest.
    fn relax(&self, sys: &mut System) -> Result<RelaxReport, RelaxError>;
}

impl Relaxer for Fire {
    fn relax(&self, sys: &mut System) -> Result<RelaxReport, RelaxError> {
        Fire::relax(self, sys)
    }
}

impl Relaxer for DampedDynamics {
    fn relax(&self, sys: &mut System) -> Result<RelaxReport, RelaxError> {
        DampedDynamics::relax(self, sys)
    }
}
