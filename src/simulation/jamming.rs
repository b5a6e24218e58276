//! When a sheared packing counts as jammed.
//!
//! Pure shear at constant area can unjam a packing compressed close to its
//! jamming point (static liquefaction): the pressure collapses by orders of
//! magnitude and the contact network loses rigidity. Such a state has no
//! meaningful τ/p or force distribution, so every state is classified and
//! only jammed states enter a fit across states.
//!
//! A state is jammed when both hold:
//!
//! - p ≥ [`JAMMED_PRESSURE_FRACTION`] · p₀, with p₀ the pressure of the
//!   compressed state (γ = 0): a relaxed unjammed packing keeps only
//!   rounding-level pressure, many decades below p₀;
//! - Z without rattlers ≥ [`JAMMED_MIN_COORDINATION`] = d + 1 = 3, the
//!   isostatic bound of frictional disks (2 N_c constraints ≥ 3 N degrees of
//!   freedom).
//!
//! A simulated state must moreover have been relaxed to the relative
//! criterion (max|F|/⟨f_n⟩ ≤ tol, [`dem_relax::StopReason::Converged`]): a
//! state that met only the absolute force floor has forces at the rounding
//! level of its overlaps, where a relative residual means nothing, and is
//! counted unjammed ([`crate::store::ShearRecord::criterion`]).

// The test of a state itself lives beside the state's summary in dem-core
// (`StateSummary::is_jammed`); this module adds what a stored run knows.
pub use dem_core::observables::{JAMMED_MIN_COORDINATION, JAMMED_PRESSURE_FRACTION, is_jammed};

/// Whether a stored state is jammed: [`is_jammed`], and its relaxation met
/// the relative criterion (`criterion` is `None` for contact data that do
/// not say; a state at the force floor is never jammed, see the module
/// docs).
///
/// ```
/// use dem_relax::StopReason;
/// use softshear::jamming::is_jammed_state;
/// assert!(is_jammed_state(8e-4, 1e-3, 3.4, Some(StopReason::Converged)));
/// assert!(is_jammed_state(8e-4, 1e-3, 3.4, None));
/// assert!(!is_jammed_state(8e-4, 1e-3, 3.4, Some(StopReason::ForceFloor)));
/// assert!(!is_jammed_state(1e-12, 1e-3, 3.4, Some(StopReason::Converged)));
/// ```
pub fn is_jammed_state(
    pressure: f64,
    p0: f64,
    z_without_rattlers: f64,
    criterion: Option<dem_relax::StopReason>,
) -> bool {
    is_jammed(pressure, p0, z_without_rattlers)
        && criterion.is_none_or(|c| c == dem_relax::StopReason::Converged)
}
