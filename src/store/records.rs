//! The records a run persists beside its states: one line of the
//! compression log and the compression's adaptive-step state (both
//! dem-relax's, [`dem_relax::quasistatic`]), one line of the shear log.
//! They are fields of every [`super::Snapshot`] (so the snapshots alone
//! rebuild the CSV logs) and the rows of `compression.csv` and
//! `shear.csv`, whose headers are their field names
//! ([`super::write_csv`]).

use dem_relax::StopReason;
use dem_relax::quasistatic;
use serde::{Deserialize, Serialize};

/// One line of the compression log: dem-relax's record of a compression
/// step ([`quasistatic::compression_step`]).
pub use dem_relax::quasistatic::CompressionRecord;

/// The compression's adaptive-step state and log. Stored in this order
/// (the state's fields, then the log: the layout of the snapshots before
/// the state moved to dem-relax).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct CompressionState {
    /// The state between steps: steps tried, the next relative step, the
    /// last jammed state for the extrapolation, whether the target is
    /// reached.
    pub state: quasistatic::CompressionState,
    /// Every step tried.
    pub log: Vec<CompressionRecord>,
}

/// Summary of one stored shear state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ShearRecord {
    /// State number.
    pub step: usize,
    /// Strain γ of the state: (1 − a²)/(2a) of the cell under pure shear,
    /// k Δγ under simple shear (the accumulated tilt over L_y, not the
    /// cell's tilt over L_y, which is γ modulo the Lees–Edwards flips).
    pub gamma: f64,
    /// Aspect ratio a = L_y/L_x (1 throughout simple shear, which keeps
    /// both lengths).
    pub aspect: f64,
    /// Pressure p.
    pub pressure: f64,
    /// Shear stress τ.
    pub shear_stress: f64,
    /// τ/p.
    pub stress_ratio: f64,
    /// Direction of the major principal stress, degrees from x.
    pub major_axis_deg: f64,
    /// Coordination number Z.
    pub z: f64,
    /// Coordination without rattlers.
    pub z_without_rattlers: f64,
    /// Mean overlap.
    pub mean_overlap: f64,
    /// Fraction of sliding contacts.
    pub sliding_fraction: f64,
    /// Relaxation iterations (0 for the compressed state's record).
    pub iterations: usize,
    /// Final force residual max|F|/⟨f_n⟩.
    pub residual_force: f64,
    /// Final torque residual max|T|/R/⟨f_n⟩.
    pub residual_torque: f64,
    /// Whether the state is jammed ([`crate::jamming::is_jammed`], against
    /// the pressure of state 0).
    pub jammed: bool,
    /// Which convergence criterion its relaxation met
    /// ([`dem_relax::Residuals::criterion`]): `converged` (relative
    /// residuals within the tolerance), `force-floor` (forces at the
    /// rounding level: such a state is never jammed, see
    /// [`crate::jamming`]) or `no-contacts`; empty if not known.
    pub criterion: Option<StopReason>,
}
