//! # dem-core: soft frictional disks in a periodic cell
//!
//! Particles, the contact law and its tangential history, neighbour search,
//! deterministic parallel force evaluation, damped dynamics, LAMMPS data
//! files and the observables of one state.
//!
//! ## Conventions
//! - Pair vector r_ij = r_i − r_j (minimum image), normal n = r_ij/|r_ij|
//!   (from j to i), tangent t = ẑ × n = (−n_y, n_x); overlap
//!   δ = R_i + R_j − |r_ij|.
//! - Force on i: F_ij = f_n n + f_t t, with f_n = k_n s δ − γ_n m_eff v_n and
//!   f_t = −k_t s ξ − γ_t m_eff v_t capped at μ f_n (Coulomb), ξ the signed
//!   tangential spring, s the law's stiffness factor (1, or √(R* δ)); f_n,
//!   f_t and ξ are unchanged by swapping i and j.
//! - Torques T_i = −ρ_i f_t, T_j = −ρ_j f_t, lever arms ρ = R − δ/2.
//! - Spring increment from displacements between evaluations,
//!   Δξ = d Δφ − (ρ_i Δθ_i + ρ_j Δθ_j) with Δφ the turn of the branch
//!   vector (= t_mid·Δr_ij to first order): affine cell steps load the
//!   springs, rigid rotations and rolling leave them unchanged, and nothing
//!   depends on the integrator's velocities.
//! - Units r̄ = 1, k_n = 1, areal density 1: m = π R², I = m R²/2.
//! - Stress σ_ab = (1/A) Σ_c F_a l_b with l = r_ij, compression positive.
//!
//! [`System`] is the entry point.
//!
//! ## The contact law
//! The linear spring–dashpot law or the Hertz–Mindlin law
//! ([`ContactLaw`]), with Coulomb friction and a scalar tangential spring
//! ([`ContactParams`], [`contact_force`]). Both have the form below with a
//! stiffness factor s that multiplies k_n and k_t: s = 1 for the linear law,
//! s = a = √(R* δ) (the Hertzian contact radius, R* = R_i R_j/(R_i + R_j))
//! for Hertz–Mindlin, whose normal force k_n √(R* δ) δ is Hertz's and whose
//! tangential stiffness k_t a is Mindlin's without micro-slip (LAMMPS
//! `pair granular hertz/material … tangential mindlin`).
//!
//! For a contact between i and j with r_ij = r_i − r_j (minimum image),
//! d = |r_ij|, n = r_ij/d, t = ẑ × n and overlap δ = R_i + R_j − d > 0:
//!
//! - lever arms ρ_i = R_i − δ/2, ρ_j = R_j − δ/2 (contact point at the centre
//!   of the overlap, so ρ_i + ρ_j = d);
//! - relative velocities v_n = v_ij·n, v_t = v_ij·t − (ρ_i ω_i + ρ_j ω_j);
//! - normal force f_n = k_n s δ − γ_n m_eff v_n, m_eff = m_i m_j/(m_i + m_j);
//! - tangential trial force f_t = −k_t s ξ − γ_t m_eff v_t, with ξ the signed
//!   spring elongation along t;
//! - Coulomb cap: if |f_t| > μ max(f_n, 0) the contact slides,
//!   f_t = μ max(f_n, 0) sign(f_t), and the spring is reset to
//!   ξ = −(f_t + γ_t m_eff v_t)/(k_t s);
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
//! Optional rolling resistance ([`RollingResistance`], LAMMPS `rolling
//! sds` in 2D without its dashpot) adds a rolling spring ξ_r with
//! Δξ_r = R* (Δθ_i − Δθ_j), force f_r = −k_r s ξ_r capped at
//! μ_r max(f_n, 0) like the tangential spring, and the torques
//! T_i += R* f_r, T_j −= R* f_r ([`rolling_torque`]).
//!
//! ## Validation
//! Input is checked where it enters, with typed [`CoreError`]s, so that no
//! corrupt value reaches the hot loops: [`Particles::new`] and
//! [`Particles::validate`] (for deserialised sets: array lengths, finite
//! values, radii, m = π R², I = m R²/2, image counters),
//! [`ContactHistory::validate`], `Cell::validate` (dem-box), and the
//! neighbour rebuild (coincident disks, absurd positions, cell too small).
//! [`System::new`] and [`System::from_parts`] run all of them;
//! [`lammps::parse_data`] checks its file likewise, naming the line.
//!
//! ## Determinism
//! Forces are bit-identical for any rayon thread count: the disks are cut
//! into fixed blocks of consecutive indices; pairs inside a block are
//! scattered into its disks in pair order, pairs across blocks go through a
//! per-pair buffer and a fixed-order gather, and one thread runs exactly the
//! same tasks as several (see the `forces` module).
//!
//! ## Modules, and who owns what
//! One module owns each concept, with its invariants documented beside it:
//!
//! | module | owns | invariant |
//! |---|---|---|
//! | `math` | the scalar and vector types | f64 everywhere |
//! | `error` | [`CoreError`] | every failure is typed, none panics |
//! | [`reduce`] | fixed-order sums and maxima | the same bits on any pool |
//! | `particles` | [`Particles`] (structure of arrays) | equal lengths, m = π R², I = m R²/2 |
//! | `contact_law` | the law: parameters, equations once, scalar and 4-lane forms | both forms give the same bits |
//! | `search` | the pair search by bins | every pair within the cut-off, once, sorted by (i, j, k) |
//! | `history` | [`ContactHistory`] (keyed by (i, j, K)), its carry-over across rebuilds, the disks' reference angles | history exactly while touching, keys image-invariant |
//! | `pair_list` | the pairs in block order (`BLOCK`, `Layout`), their kernel records and [`NeighborPair`] | the layout describes the records; untouched pairs have ξ = 0 |
//! | `schedule` | parallel passes that keep each thread on its disks | results in task order, whichever thread ran a task |
//! | `neighbors` | [`NeighborList`]: the Verlet skin, the rebuild criterion, the rebuild | no pair within reach is missing until the bound reaches the skin |
//! | `forces` | the evaluation: packing pass, kernel, gather, and the kernel's workspace | bit-identical forces for any thread count |
//! | `system` | [`System`]: cell, disks, law, list and evaluator together | a system is checked where it enters |
//! | `dynamics` | damped velocity Verlet | the fused update equals separate passes bit for bit |
//! | [`observables`] | contact list, stress, coordination of one state | elastic forces at rest |
//! | [`lammps`] | LAMMPS data files | — |
//!
//! The modules, from the bottom up, each using only modules before it in
//! this list (the `use crate::…` lines of each file; no cycles):
//! `math`, `error`, `reduce`, `particles`, `contact_law`, `search`,
//! `history`, `pair_list`, `schedule`, `neighbors`, `forces`, `system`,
//! `dynamics`, `observables`, `lammps`. Inside `contact_law`: `params`,
//! `equations`, then `scalar` and `lanes`; inside `forces`: `shuffle` and
//! `pack`, `kernel`, then the module itself. Submodules never use their
//! parent, whose file only declares and re-exports them (or, in `forces`,
//! composes them).

/// The README's code blocks, compiled as doctests (`cargo test --doc`).
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;

mod contact_law;
mod dynamics;
mod error;
mod forces;
mod history;
pub mod lammps;
mod math;
mod neighbors;
pub mod observables;
#[cfg(feature = "packing")]
pub mod packing;
mod pair_list;
mod particles;
pub mod reduce;
mod schedule;
mod search;
mod system;

pub use contact_law::{
    ContactForce, ContactGeometry, ContactLaw, ContactParams, RollingResistance, contact_force,
    contact_velocities, effective_mass, rolling_increment, rolling_torque, spring_increment,
};
pub use dynamics::DynamicsParams;
pub use error::CoreError;
pub use forces::{DiskUpdate, ForceTotals};
pub use history::ContactHistory;
pub use math::{Image, Real, Vector};
pub use neighbors::NeighborList;
pub use pair_list::NeighborPair;
pub use particles::{Particles, ParticlesMut};
pub use system::{Dashpots, System};
