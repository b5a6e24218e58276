//! The linear spring–dashpot contact law with Coulomb friction and a scalar
//! tangential spring.
//!
//! For a contact between i and j with r_ij = r_i − r_j (minimum image),
//! d = |r_ij|, n = r_ij/d, t = ẑ × n and overlap δ = R_i + R_j − d > 0:
//!
//! - lever arms ρ_i = R_i − δ/2, ρ_j = R_j − δ/2 (contact point at the centre
//!   of the overlap, so ρ_i + ρ_j = d);
//! - relative velocities v_n = v_ij·n, v_t = v_ij·t − (ρ_i ω_i + ρ_j ω_j);
//! - normal force f_n = k_n δ − γ_n m_eff v_n, m_eff = m_i m_j/(m_i + m_j);
//! - tangential trial force f_t = −k_t ξ − γ_t m_eff v_t, with ξ the signed
//!   spring elongation along t;
//! - Coulomb cap: if |f_t| > μ max(f_n, 0) the contact slides,
//!   f_t = μ max(f_n, 0) sign(f_t), and the spring is reset to
//!   ξ = −(f_t + γ_t m_eff v_t)/k_t;
//! - force on i: F_ij = f_n n + f_t t (on j: −F_ij); torques
//!   T_i = −ρ_i f_t and T_j = −ρ_j f_t (same sign, like meshing gears).
//!
//! The spring increment between two evaluations is the relative tangential
//! displacement of the contact points, Δξ = d Δφ − (ρ_i Δθ_i + ρ_j Δθ_j),
//! with Δφ the angle the branch vector turned (to first order
//! d Δφ = t_mid·Δr_ij); it contains any affine cell deformation automatically
//! and is exactly zero for rigid rotations and rolling (see
//! [`spring_increment`]).
//! In 2D the scalar ξ lives in the co-rotating contact frame, so the
//! rotate-and-rescale step of 3D codes is exact and implicit.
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
pub use params::ContactParams;
pub use scalar::{
    ContactForce, ContactGeometry, contact_force, contact_velocities, effective_mass,
    spring_increment,
};
