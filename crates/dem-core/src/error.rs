//! Typed errors of dem-core.

use std::path::PathBuf;

/// What was wrong with a particle set, a parameter or a system.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CoreError {
    /// A per-particle value is invalid.
    #[error("particle {index}: {field} = {value} is invalid: {reason}")]
    InvalidParticle {
        /// Index of the particle.
        index: usize,
        /// Which field.
        field: &'static str,
        /// The value given.
        value: f64,
        /// Why it is invalid.
        reason: &'static str,
    },
    /// Per-particle arrays of different lengths.
    #[error("particle arrays differ in length: {what} has {got}, expected {expected}")]
    LengthMismatch {
        /// Which array.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The number of particles.
        expected: usize,
    },
    /// A contact or neighbour parameter is invalid.
    #[error("parameter `{name}` = {value} is invalid: {reason}")]
    InvalidParameter {
        /// Which parameter.
        name: &'static str,
        /// The value given.
        value: f64,
        /// Why it is invalid.
        reason: &'static str,
    },
    /// The cell is too small for the interaction range.
    #[error(
        "cell too small: perpendicular width {width} must exceed the largest disk diameter plus skin, {needed}"
    )]
    CellTooSmall {
        /// Smallest perpendicular width of the cell.
        width: f64,
        /// Smallest width needed.
        needed: f64,
    },
    /// More disks than the neighbour list can index.
    #[error("{count} disks: the neighbour list indexes at most {max}")]
    TooManyDisks {
        /// The number of disks.
        count: usize,
        /// The largest number supported.
        max: usize,
    },
    /// Two disks at exactly the same position (or one on a periodic image
    /// of the other): a touching pair at zero distance has no contact
    /// normal, and its forces would be NaN.
    #[error("disks {i} and {j} are at the same position: a zero-distance contact has no normal")]
    CoincidentDisks {
        /// The first disk (i < j).
        i: u32,
        /// The second disk.
        j: u32,
    },
    /// Random placement found no free spot for a disk
    /// ([`crate::packing::random_packing`]).
    #[error(
        "could not place disk {index} of {n} without overlap at packing fraction {phi} after {attempts} attempts; lower the starting packing fraction"
    )]
    Placement {
        /// Index of the disk that failed.
        index: usize,
        /// Number of disks.
        n: usize,
        /// Starting packing fraction.
        phi: f64,
        /// Attempts made.
        attempts: usize,
    },
    /// An entry of a contact history (e.g. a snapshot's) is invalid.
    #[error("contact history entry {index} (disks {i}, {j}): {reason}")]
    InvalidHistory {
        /// Index of the entry in the history.
        index: usize,
        /// Its first disk.
        i: u32,
        /// Its second disk.
        j: u32,
        /// What is wrong with it.
        reason: String,
    },
    /// A cell error from dem-box.
    #[error(transparent)]
    Cell(#[from] dem_box::CellError),
    /// A malformed LAMMPS data file.
    #[error("{path}:{line}: {message}")]
    Parse {
        /// The file (or `<input>`).
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What was wrong.
        message: String,
    },
    /// An I/O error on a file.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}
