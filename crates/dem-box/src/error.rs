//! Errors of cell construction and deformation.

/// What was wrong with a requested cell or deformation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CellError {
    /// A cell length or tilt is not a finite number.
    #[error("cell parameter `{name}` is not finite: {value}")]
    NotFinite {
        /// Which parameter (`lx`, `ly`, `tilt`, …).
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A cell length is zero or negative.
    #[error("cell length `{name}` must be positive, got {value}")]
    NonPositiveLength {
        /// Which length (`lx` or `ly`).
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A cell length is positive and finite but outside the range
    /// [`Cell::MIN_LENGTH`](crate::Cell::MIN_LENGTH),
    /// [`Cell::MAX_LENGTH`](crate::Cell::MAX_LENGTH) in which the area, the
    /// squared lengths and the inverse of the cell matrix are normal numbers.
    #[error(
        "cell length `{name}` = {value} is outside [{min}, {max}]: its area or inverse would underflow or overflow"
    )]
    LengthOutOfRange {
        /// Which length (`lx` or `ly`).
        name: &'static str,
        /// The value given.
        value: f64,
        /// Smallest length allowed.
        min: f64,
        /// Largest length allowed.
        max: f64,
    },
    /// A cell's cached inverse or reduced basis does not match its matrix
    /// (a cell that did not come from a constructor of this crate).
    #[error("cell is inconsistent: {reason}")]
    Inconsistent {
        /// What does not match.
        reason: &'static str,
    },
    /// The tilt is outside the range the cell allows, |tilt| ≤ lx/2.
    #[error("cell tilt {tilt} is outside [-lx/2, lx/2] with lx = {lx}; flip the cell first")]
    TiltOutOfRange {
        /// The tilt given.
        tilt: f64,
        /// The cell length along x.
        lx: f64,
    },
    /// A deformation parameter is out of its domain.
    #[error("deformation parameter `{name}` = {value} is invalid: {reason}")]
    InvalidDeformation {
        /// Which parameter.
        name: &'static str,
        /// The value given.
        value: f64,
        /// Why it is invalid.
        reason: &'static str,
    },
}
