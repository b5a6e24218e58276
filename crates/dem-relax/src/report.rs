//! What a relaxation reports.

use dem_core::Real;
use serde::{Deserialize, Serialize};

use crate::criterion::{Residuals, StopReason};

/// Summary of one relaxation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RelaxReport {
    /// Iterations (force evaluations after the first).
    pub iterations: usize,
    /// Residuals of the final state.
    pub residuals: Residuals,
    /// The tolerance asked for.
    pub tolerance: Real,
    /// Why it stopped.
    pub reason: StopReason,
    /// FIRE restarts (steps with P ≤ 0); 0 for damped dynamics.
    pub restarts: usize,
    /// Neighbour-list rebuilds during the relaxation.
    pub rebuilds: u64,
}
