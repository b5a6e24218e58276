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

mod analysis;
pub mod calibrate;
#[cfg(feature = "cli")]
pub mod cli;
mod config;
pub mod contact_data;
pub mod ensemble;
mod error;
pub mod export;
// The figures' plotting model and renderer. Not part of the API (hidden
// from the docs, no semver promise): public only so that the repository's
// benches draw their figures with the report's code (`benches/scaling.rs`).
#[cfg(feature = "figures")]
#[doc(hidden)]
pub mod figures;
pub mod jamming;
mod packing;
pub mod paper;
pub mod predictor;
mod protocol;
#[cfg(feature = "figures")]
pub mod report;
pub mod store;
pub mod stress_control;
pub mod sweep;
pub mod tables;

pub use analysis::{
    AnalysisOptions, CrossStateFits, FitFailures, JointInput, RunAnalysis, STEP_SCATTER_GAMMA,
    SelectedStates, StateAnalysis, StateContacts, analyse_contacts, analyse_contacts_keeping_input,
    analyse_run, analyse_series, analyse_state, contact_set,
};
pub use config::{
    CompressionParams, MAX_SHEAR_STATES, OnUnjam, RelaxerChoice, RunConfig, ShearParams,
    ShearProtocol, SpringLoading,
};
pub use error::{Error, Result};
pub use packing::{BYTES_PER_DISK, MAX_DISKS, PackingParams, random_packing};
pub use protocol::{Control, Observer, Silent, is_complete, run};

/// Writes what an analysed run produces into `run_dir`: the tables
/// (`analysis/`), and with the default feature `figures` also the figures
/// (`figures/`) and `report.md` ([`report::write_report`]).
pub fn write_results(run_dir: &std::path::Path, analysis: &RunAnalysis) -> Result<()> {
    #[cfg(feature = "figures")]
    report::write_report(run_dir, analysis)?;
    #[cfg(not(feature = "figures"))]
    tables::write_tables(analysis, &run_dir.join("analysis"))?;
    Ok(())
}

/// Analyses the run in `run_dir` ([`analyse_run`]) and writes its results
/// ([`write_results`]) holding the run's lock from the first state read
/// to the last file written, as `softshear run --analyse-only` does: a
/// directory another process runs or analyses is refused
/// ([`Error::Locked`]).
pub fn analyse_and_write(
    run_dir: &std::path::Path,
    options: &AnalysisOptions,
) -> Result<RunAnalysis> {
    let _lock = store::RunDir::new(run_dir).lock()?;
    let analysis = analyse_run(run_dir, options)?;
    write_results(run_dir, &analysis)?;
    Ok(analysis)
}
