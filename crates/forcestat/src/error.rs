//! Typed errors of forcestat: every variant says what was wrong and where.

/// Result alias used throughout the crate.
pub type Result<T> = std::result::Result<T, ForcestatError>;

/// Everything that can go wrong in forcestat. Library code never panics on
/// user input; it returns one of these.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ForcestatError {
    /// A contact sample has an invalid field (negative normal force, NaN, ...).
    #[error("contact {index}: field `{field}` = {value} is invalid: {reason}")]
    InvalidContact {
        /// Zero-based index of the contact in the input.
        index: usize,
        /// Name of the offending field (`f_n`, `f_t`, `alpha`, `l_x`, `l_y`).
        field: &'static str,
        /// The offending value.
        value: f64,
        /// Why it was rejected.
        reason: &'static str,
    },
    /// The values are finite but so large that a sum over the contacts (a
    /// mean force, the stress) overflows `f64`: every normalised force
    /// would be 0 and the anisotropies NaN.
    #[error("the sum of `{quantity}` overflows at contact {index}: values too large to average")]
    Overflow {
        /// The quantity summed (`f_n`, `|f_t|`, `F·l`, `f`).
        quantity: &'static str,
        /// Zero-based index of the contact at which the sum overflows.
        index: usize,
    },
    /// A data point of a fit (not a contact: a strain and a fitted value, a
    /// binned angle and its standard error) is invalid.
    #[error("{fit}: point {index}: `{field}` = {value} is invalid: {reason}")]
    InvalidPoint {
        /// Which fit (`tanh fit`, `harmonic fit`).
        fit: &'static str,
        /// Zero-based index of the point.
        index: usize,
        /// Name of the offending input (`x`, `y`, `sigma`).
        field: &'static str,
        /// The offending value.
        value: f64,
        /// Why it was rejected.
        reason: &'static str,
    },
    /// Input slices that must have equal lengths do not.
    #[error("input `{field}` has length {got}, expected {expected}")]
    LengthMismatch {
        /// Name of the slice with the wrong length.
        field: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// Too few samples for the requested estimator.
    #[error("{what}: need at least {needed} samples, got {got}")]
    TooFewSamples {
        /// Which estimator.
        what: &'static str,
        /// Minimum number of samples.
        needed: usize,
        /// Number of samples given.
        got: usize,
    },
    /// A parameter is out of its admissible range.
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Offending value.
        value: f64,
        /// Admissible range or reason.
        reason: &'static str,
    },
    /// A CSV row or header is malformed.
    #[error("CSV line {line}, field `{field}`: {message}")]
    Csv {
        /// One-based line number in the file.
        line: usize,
        /// Column name (or `header`).
        field: String,
        /// What was wrong.
        message: String,
    },
    /// An I/O error while reading or writing `path`.
    #[error("I/O error on {path}: {source}")]
    Io {
        /// File path (or `<reader>`/`<writer>`).
        path: String,
        /// Underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A fit could not be carried out.
    #[error("fit of {what} failed: {message}")]
    FitFailed {
        /// Which fit.
        what: &'static str,
        /// Why.
        message: String,
    },
    /// A name or value given as text could not be read.
    #[error("cannot read the {what}: {message}")]
    Parse {
        /// What was read.
        what: &'static str,
        /// Why it was refused.
        message: String,
    },
}
