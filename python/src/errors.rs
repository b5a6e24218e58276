//! Rust errors → Python exceptions, with the Rust message unchanged.
//!
//! | Rust | Python |
//! |---|---|
//! | bad input to an estimator (NaN, negative force, lengths, a parameter, a CSV) | `ValueError` |
//! | a configuration (a value, a file, another run's directory) | `softshear.ConfigError` (a `ValueError`) |
//! | a stored file that fails its checks (checksum, foreign or missing state) | `softshear.IntegrityError` |
//! | a directory another process holds | `softshear.LockedError` |
//! | a fit that does not converge | `softshear.FitError` |
//! | a relaxation, compression or placement that fails | `softshear.SimulationError` |
//! | I/O | `OSError` (`FileNotFoundError` for a missing file) |
//!
//! Every softshear exception but `ConfigError` derives from
//! `softshear.SoftshearError`.

use forcestat::ForcestatError;
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyFileNotFoundError, PyOSError, PyValueError};
use pyo3::prelude::*;

create_exception!(
    _native,
    SoftshearError,
    PyException,
    "Base class of softshear's own exceptions."
);
create_exception!(
    _native,
    IntegrityError,
    SoftshearError,
    "A stored file failed its checks (checksum, a state of another run, a missing state)."
);
create_exception!(
    _native,
    LockedError,
    SoftshearError,
    "Another process holds the run directory's lock."
);
create_exception!(
    _native,
    FitError,
    SoftshearError,
    "A fit did not converge or the data do not determine it."
);
create_exception!(
    _native,
    SimulationError,
    SoftshearError,
    "The protocol failed: a relaxation, the compression, the random placement or the stress servo."
);
create_exception!(
    _native,
    ConfigError,
    PyValueError,
    "An invalid configuration: a value, a file, or a directory holding another run."
);

/// Adds the exception classes to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("SoftshearError", py.get_type::<SoftshearError>())?;
    m.add("IntegrityError", py.get_type::<IntegrityError>())?;
    m.add("LockedError", py.get_type::<LockedError>())?;
    m.add("FitError", py.get_type::<FitError>())?;
    m.add("SimulationError", py.get_type::<SimulationError>())?;
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    Ok(())
}

/// The Python exception of a softshear error.
pub fn run_error(e: softshear::Error) -> PyErr {
    use softshear::Error as E;
    let msg = e.to_string();
    match e {
        E::Config { .. }
        | E::ConfigFile { .. }
        | E::ConfigMismatch { .. }
        | E::Field { .. }
        | E::SweepSpec { .. } => ConfigError::new_err(msg),
        E::Store { .. } => IntegrityError::new_err(msg),
        E::Locked { .. } => LockedError::new_err(msg),
        E::ContactData { .. } => PyValueError::new_err(msg),
        E::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(msg)
        }
        E::Io { .. } => PyOSError::new_err(msg),
        E::Relax { .. }
        | E::Compression { .. }
        | E::Core(softshear::dem_core::CoreError::Placement { .. })
        | E::StressControl { .. } => SimulationError::new_err(msg),
        E::Stat(s) => stat_error(s),
        _ => SoftshearError::new_err(msg),
    }
}

/// The Python exception of an error reading or validating a
/// configuration: [`ConfigError`] (also for the lower crates' parameter
/// checks, e.g. a negative μ), `FileNotFoundError` for a missing file.
pub fn config_error(e: softshear::Error) -> PyErr {
    match e {
        softshear::Error::Io { .. } => run_error(e),
        e => ConfigError::new_err(e.to_string()),
    }
}

/// The Python exception of a forcestat error: `ValueError` for bad input.
pub fn stat_error(e: ForcestatError) -> PyErr {
    use ForcestatError as F;
    let msg = e.to_string();
    match e {
        F::FitFailed { .. } => FitError::new_err(msg),
        F::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(msg)
        }
        F::Io { .. } => PyOSError::new_err(msg),
        _ => PyValueError::new_err(msg),
    }
}

/// A serde conversion error (a value Python sent that the Rust type does
/// not take) as `ValueError`.
pub fn conversion_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}
