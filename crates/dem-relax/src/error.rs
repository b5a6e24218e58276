//! Errors of the relaxers.

use crate::report::RelaxReport;

/// Why a relaxation failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RelaxError {
    /// The iteration budget ran out before the criterion was met.
    #[error(
        "not converged after {} iterations: force residual {:.3e}, torque residual {:.3e} (tolerance {:.1e})",
        .report.iterations, .report.residuals.force, .report.residuals.torque, .report.tolerance
    )]
    NotConverged {
        /// The state of the relaxation when it stopped.
        report: RelaxReport,
    },
    /// FIRE kept going uphill (P ≤ 0) for more consecutive iterations than
    /// allowed.
    #[error("FIRE stuck: {} consecutive uphill steps after {} iterations", .uphill, .report.iterations)]
    Stuck {
        /// Consecutive uphill steps.
        uphill: usize,
        /// The state of the relaxation when it stopped.
        report: RelaxReport,
    },
    /// A parameter is invalid.
    #[error("relaxation parameter `{name}` = {value} is invalid: {reason}")]
    InvalidParameter {
        /// Which parameter.
        name: &'static str,
        /// The value given.
        value: f64,
        /// Why.
        reason: &'static str,
    },
    /// A FIRE state was handed a system of another size than the one it
    /// was started on.
    #[error("FIRE state of {state_disks} disks used on a system of {system_disks} disks")]
    StateMismatch {
        /// Disks of the system the state was started on.
        state_disks: usize,
        /// Disks of the system it was used on.
        system_disks: usize,
    },
    /// An error of the underlying system (e.g. the cell became too small).
    #[error(transparent)]
    Core(#[from] dem_core::CoreError),
    /// The deformation of a quasi-static step (or the preparation after
    /// it) failed before the relaxation started
    /// ([`crate::quasistatic::deform_then_relax`]). A failed deformation
    /// leaves the system as it was; a failed preparation leaves it deformed.
    #[error("the quasi-static step's deformation failed: {0}")]
    Deform(#[source] dem_core::CoreError),
}
