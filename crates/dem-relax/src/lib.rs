//! # dem-relax: quasi-static relaxation of frictional disk packings
//!
//! [`Fire`] is FIRE 2.0 (semi-implicit Euler, Guénolé et al. 2020) over
//! translations **and rotations**: power P = Σ F·v + T ω, velocity mixing over
//! the combined (x, y, θ) vector, tangential springs evolving during the
//! relaxation, no contact dashpots, and Δt_max derived from the stiffest
//! mode. With the default feature `argmin` it is also a real
//! `argmin::core::Solver` (`FireSolver`), so argmin's executor and
//! observers can drive it. [`DampedDynamics`] relaxes with viscous damped dynamics behind the
//! same [`Relaxer`] interface, for cross-checks.
//!
//! On top of any [`Relaxer`], [`quasistatic`] offers one quasi-static step
//! (deform the cell and the disks affinely, relax, report:
//! [`quasistatic::deform_then_relax`]) and the isotropic compression to a
//! target mean overlap ⟨δ⟩ or pressure p ([`quasistatic::compress_to`],
//! step by step [`quasistatic::compression_step`]), so that a downstream
//! crate can write its own protocol.
//!
//! ## Criterion
//! A state is relaxed when
//!
//! max_i |F_i| ≤ tol ⟨|f_n|⟩  and  max_i |T_i|/R_i ≤ tol ⟨|f_n|⟩,
//!
//! tol = 1e-8 by default, on the elastic forces at rest (no dashpots); a
//! state with no contacts is relaxed by definition. Success is a
//! [`RelaxReport`] in `Ok`; running out of iterations is
//! [`RelaxError::NotConverged`] carrying the report.
//!
//! ## Reference
//! E. Bitzek et al., PRL 97, 170201 (2006); J. Guénolé et al., Comput.
//! Mater. Sci. 175, 109584 (2020).

/// The README's code blocks, compiled as doctests (`cargo test --doc`).
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;

#[cfg(feature = "argmin")]
mod argmin_solver;
mod criterion;
mod damped;
mod error;
mod fire;
mod inertia;
pub mod quasistatic;
mod relaxer;
mod report;

#[cfg(feature = "argmin")]
pub use argmin_solver::{FireIterState, FireSolver};
pub use criterion::{Residuals, StopReason, effective_floor};
pub use damped::{DampedDynamics, DampedParams};
pub use error::RelaxError;
pub use fire::{Fire, FireParams, FireState, FireSums, KickBound, Mixing};
pub use inertia::{FireInertia, MASS_REFRESH_INTERVAL};
pub use relaxer::Relaxer;
pub use report::RelaxReport;
