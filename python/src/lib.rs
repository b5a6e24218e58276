//! `softshear._native`: the Rust half of the Python package `softshear`
//! (PyO3, built by maturin into an abi3 extension module).
//!
//! The bindings convert types and map errors; everything else comes from
//! the Rust crates: states are read and checked by [`softshear::store`],
//! evaluated by [`softshear::export::evaluated_state`] (what every export
//! writes), runs are [`softshear::run`], analyses
//! [`softshear::analyse_and_write`], and every estimator is forcestat's.
//! The Python layer (`python/softshear/__init__.py`) wraps these functions
//! in typed objects with docstrings.
//!
//! | module | owns |
//! |---|---|
//! | [`errors`] | Rust errors → Python exceptions |
//! | [`arrays`] | numpy arrays in and out |
//! | [`rundir`] | `open_run`: a run directory and its states |
//! | [`running`] | `run` and `analyse`: the protocol, GIL released, progress and Ctrl-C |
//! | [`stats`] | forcestat's estimators on numpy arrays |

use pyo3::prelude::*;

pub mod arrays;
pub mod errors;
pub mod rundir;
pub mod running;
pub mod stats;

/// The extension module `softshear._native`.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    rundir::register(m)?;
    running::register(m)?;
    stats::register(m)?;
    Ok(())
}
