//! Errors of the protocol, the store and the pipeline.

use std::path::PathBuf;

/// What went wrong in a softshear run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A configuration value is invalid.
    #[error("configuration: `{field}` = {value} is invalid: {reason}")]
    Config {
        /// Which field.
        field: &'static str,
        /// Its value, as text.
        value: String,
        /// Why.
        reason: String,
    },
    /// A field set by its dotted path ([`crate::FieldEdit`]) does not exist
    /// or cannot take the value.
    #[error("configuration: `{path}`: {message}")]
    Field {
        /// The field's path (or the paths of the edits, when the edited
        /// configuration as a whole cannot be read).
        path: String,
        /// Why.
        message: String,
    },
    /// The stress servo could not bring an axis to its target stress
    /// ([`crate::stress_control`]).
    #[error("{stage}: stress control: {message}")]
    StressControl {
        /// Which state (e.g. `shear state 12`).
        stage: String,
        /// What was reached, and why it stopped.
        message: String,
    },
    /// The compression failed to reach its target overlap.
    #[error("compression step {step}: {message}")]
    Compression {
        /// The step at which it gave up.
        step: usize,
        /// Why, and what to change.
        message: String,
    },
    /// The output directory holds a run with a different configuration.
    #[error("{dir}: holds a run with a different configuration ({what}); use another directory")]
    ConfigMismatch {
        /// The directory.
        dir: PathBuf,
        /// What differs.
        what: String,
    },
    /// A configuration or sweep-spec file could not be read: the message
    /// names the key (unknown, missing or of the wrong type) and where.
    #[error("{path}: {message}")]
    ConfigFile {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the key and its position.
        message: String,
    },
    /// A sweep spec is invalid.
    #[error("{path}: `{field}`: {message}")]
    SweepSpec {
        /// The spec file.
        path: PathBuf,
        /// The field of the spec (e.g. `axes[1].values`).
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A calibration spec is invalid.
    #[error("{path}: `{field}`: {message}")]
    CalibrationSpec {
        /// The spec file.
        path: PathBuf,
        /// The field of the spec (e.g. `knobs[1].range`).
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A calibration cannot go on as asked.
    #[error("{dir}: {message}")]
    Calibration {
        /// The calibration directory (or the evaluation's).
        dir: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A sweep directory cannot be used as asked.
    #[error("{dir}: {message}")]
    Sweep {
        /// The sweep directory.
        dir: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A task index outside the sweep.
    #[error("{dir}: task {index} does not exist (the sweep has tasks 0 to {last})", last = .tasks.saturating_sub(1))]
    TaskIndex {
        /// The sweep directory.
        dir: PathBuf,
        /// The requested index.
        index: usize,
        /// Number of tasks.
        tasks: usize,
    },
    /// Another process holds the output directory.
    #[error(
        "{dir}: in use by {holder}, which holds the lock on {lock}: wait for it to finish, or stop it"
    )]
    Locked {
        /// The directory.
        dir: PathBuf,
        /// Who holds the lock (host, pid, start time, Slurm job).
        holder: String,
        /// The lock file.
        lock: PathBuf,
    },
    /// A stored file is corrupt or of an unknown format version.
    #[error("{path}: {message}")]
    Store {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// Contact data (`softshear analyse`) that cannot be analysed: a bad
    /// CSV, a missing column, strains that do not order a series.
    #[error("{path}: {message}")]
    ContactData {
        /// The file or directory.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// An I/O error.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// A relaxation failed.
    #[error("relaxation of {stage}: {source}")]
    Relax {
        /// Which state (e.g. `compression step 12`), with a hint where one
        /// is known.
        stage: String,
        /// The error.
        source: dem_relax::RelaxError,
    },
    /// An error of the periodic cell.
    #[error(transparent)]
    Cell(#[from] dem_box::CellError),
    /// An error of the DEM core.
    #[error(transparent)]
    Core(#[from] dem_core::CoreError),
    /// An error of the statistics.
    #[error(transparent)]
    Stat(#[from] forcestat::ForcestatError),
    /// A figure could not be drawn.
    #[error("figure {figure}: {message}")]
    Plot {
        /// Which figure.
        figure: String,
        /// What went wrong (plotters' or the PNG encoder's error, as text).
        message: String,
    },
}

impl Error {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Error {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}

/// Result alias of the softshear crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// [`Error::Config`]: `field` = `value` is invalid for `reason`.
pub(crate) fn invalid(field: &'static str, value: f64, reason: &str) -> Result<()> {
    Err(Error::Config {
        field,
        value: value.to_string(),
        reason: reason.into(),
    })
}
