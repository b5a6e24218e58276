//! The contact laws: linear spring–dashpot or Hertz–Mindlin, with Coulomb
//! friction and a scalar tangential spring.
//!
//! The equations are in the crate documentation (its section "The contact
//! law"), the public face of this private module.
//!
//! ## One source, two forms
//! The equations are written once, in `equations.rs`, generic over a number
//! type: `scalar.rs` runs them on one contact ([`contact_force`],
//! [`spring_increment`], [`contact_velocities`], [`ContactGeometry`]: the
//! public law, which observables and tests use), `lanes.rs` on four
//! contacts in the SIMD lanes of a `wide::f64x4` (the force kernel). Both
//! perform the same IEEE operations in the same order, so they agree bit for
//! bit, and a change of the physics is one edit. The parameters and their
//! domains are in `params.rs`.

mod equations;
mod lanes;
mod params;
mod scalar;

pub(crate) use equations::{ContactResult, PairMotion, geometry, touching_pair};
pub use params::{ContactLaw, ContactParams, RollingResistance};
pub use scalar::{
    ContactForce, ContactGeometry, contact_force, contact_velocities, effective_mass,
    rolling_increment, rolling_torque, spring_increment,
};
