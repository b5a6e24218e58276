//! # softshear
//!
//! Quasi-static discrete-element simulation of sheared, soft, frictional
//! disks in 2D and the statistics of their contact forces. This crate
//! composes the four libraries it re-exports:
//!
//! - [`dem_box`]: the deformable periodic cell;
//! - [`dem_core`]: disks, the frictional contact law with tangential
//!   history, neighbour lists, deterministic forces, observables;
//! - [`dem_relax`]: FIRE 2.0 over translations and rotations;
//! - [`forcestat`]: force statistics on plain contact samples;
//!
//! and adds the protocol of Boberski, Shaebani & Wolf (arXiv:1409.7804):
//! a random non-overlapping packing ([`random_packing`]) is compressed
//! isotropically by rescaling positions, relaxing after every step, until
//! the mean overlap reaches a target; it is then sheared quasi-statically at
//! constant area, a = L_y/L_x decreasing from 1 with γ = (1 − a²)/(2a),
//! relaxing and storing the state after every step ([`run`], [`store`]).
//! The shear may be simple shear instead ([`ShearProtocol`]: the cell
//! tilts, with Lees–Edwards flips, γ = k Δγ).

/// The README's code blocks, compiled as doctests (`cargo test --doc`).
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;

pub use dem_box;
pub use dem_core;
pub use dem_relax;
pub use forcestat;

// The layers, from the bottom up; each uses only those before it
// (docs/ARCHITECTURE.md): the simulation of one run, its store, the
// protocol that runs it into the store, the analysis of the stored states,
// their presentation, and the orchestration of many runs.
mod analysis;
mod error;
mod orchestration;
mod presentation;
mod protocol;
mod simulation;
pub mod store;

pub use analysis::pipeline::{
    AnalysisOptions, CrossStateFits, FitFailures, JointInput, RunAnalysis, STEP_SCATTER_GAMMA,
    SelectedStates, StateAnalysis, StateContacts, analyse_contacts, analyse_contacts_keeping_input,
    analyse_run, analyse_series, analyse_state, contact_set,
};
pub use analysis::{contact_data, ensemble, export, paper, tables};
pub use dem_core::packing::PackingParams;
pub use error::{Error, Result};
pub use orchestration::{calibrate, sweep};
pub use presentation::results::{analyse_and_write, write_results};
#[cfg(feature = "figures")]
pub use presentation::{figures, report};
pub use protocol::{Control, Observer, Silent, check_before_run, is_complete, run, run_locked};
pub use simulation::config::{
    CompressionParams, MAX_SHEAR_STATES, OnUnjam, RelaxerChoice, RunConfig, ShearParams,
    SpringLoading,
};
pub use simulation::field_path::FieldEdit;
pub use simulation::packing::{BYTES_PER_DISK, MAX_DISKS, random_packing};
pub use simulation::shear::{ShearProtocol, state_strain};
pub use simulation::{field_path, jamming, predictor, stress_control};
