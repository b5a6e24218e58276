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

/// Smallest pressure of a jammed state, as a fraction of the compressed
/// state's.
pub const JAMMED_PRESSURE_FRACTION: f64 = 1e-3;

/// Smallest coordination number without rattlers of a jammed state.
pub const JAMMED_MIN_COORDINATION: f64 = 3.0;

/// Whether a state of pressure `pressure` and coordination without rattlers
/// `z_without_rattlers` is jammed, for a compressed state of pressure `p0`.
///
/// ```
/// use softshear::jamming::is_jammed;
/// assert!(is_jammed(8e-4, 1e-3, 3.4));
/// assert!(!is_jammed(1e-12, 1e-3, 3.4)); // pressure collapsed
/// assert!(!is_jammed(8e-4, 1e-3, 2.9)); // hypostatic
/// assert!(is_jammed(8e-4, 1e-3, f64::NAN)); // coordination unknown
/// ```
/// A NaN coordination (contact data without the disks, `softshear analyse`)
/// leaves the pressure alone to decide.
pub fn is_jammed(pressure: f64, p0: f64, z_without_rattlers: f64) -> bool {
    pressure > 0.0
        && pressure >= JAMMED_PRESSURE_FRACTION * p0
        && (z_without_rattlers.is_nan() || z_without_rattlers >= JAMMED_MIN_COORDINATION)
}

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
