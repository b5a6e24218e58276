//! What a relaxation reports.

use dem_core::Real;
use serde::{Deserialize, Serialize};

use crate::Residuals;

/// Why a relaxation stopped: which convergence criterion the state met,
/// or (inside an error) why it did not.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// Both relative residuals reached the tolerance: max|F|/⟨f_n⟩ ≤ tol
    /// and max(|T|/R)/⟨f_n⟩ ≤ tol.
    Converged,
    /// The relative residuals are above the tolerance, but every force and
    /// torque is below the absolute floor ([`crate::effective_floor`]):
    /// the forces are at the rounding level of the overlaps, where a
    /// relative residual means nothing (an unjammed packing keeps contacts
    /// of overlap ~ε L whose forces no relaxer can remove).
    ForceFloor,
    /// The state has no contacts: relaxed by definition.
    NoContacts,
    /// The iteration budget ran out (only inside an error).
    IterationBudget,
    /// FIRE went uphill too many times in a row (only inside an error).
    Stuck,
}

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
