//! The starting packing of a run: dem-core's random placement
//! ([`dem_core::packing`]) with the run's own checks (the configuration's
//! errors, the memory the run will need).

use dem_box::Cell;
use dem_core::packing::{self, PackingParams};
use dem_core::{CoreError, Particles};

use crate::error::{Error, Result};

pub use dem_core::packing::MAX_DISKS;

/// Peak memory of a run per disk, bytes, rounded up (measured: 40.9 MB for
/// 20 000 disks, 18.8 MB for 2 000): [`random_packing`] refuses a packing
/// whose run would need more than the machine has available.
pub const BYTES_PER_DISK: u64 = 2048;

/// `MemAvailable` of `/proc/meminfo` in bytes (Linux; `None` elsewhere).
fn available_memory() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kib.checked_mul(1024)
}

/// dem-core's packing errors as the run's: a bad parameter is a
/// configuration error naming the field; others, a failed placement among
/// them, stay dem-core's ([`Error::Core`]).
fn run_error(e: CoreError) -> Error {
    match e {
        CoreError::InvalidParameter {
            name,
            value,
            reason,
        } => Error::Config {
            field: name,
            value: value.to_string(),
            reason: reason.into(),
        },
        e => e.into(),
    }
}

/// Checks the packing section ([`PackingParams::validate`]): at least 2
/// and at most [`MAX_DISKS`] disks, 0 < r_min ≤ r_max, 0 < φ < 0.7.
pub fn validate(p: &PackingParams) -> Result<()> {
    p.validate().map_err(run_error)
}

/// Checks that this machine has the memory for a run of `n` disks:
/// about `n` · [`BYTES_PER_DISK`] must be available (Linux'
/// `MemAvailable`; not checked elsewhere). A clear error before the
/// work instead of an abort in its middle.
pub fn check_memory(p: &PackingParams) -> Result<()> {
    let need = (p.n as u64).saturating_mul(BYTES_PER_DISK);
    if let Some(available) = available_memory()
        && need > available
    {
        return Err(Error::Config {
            field: "n",
            value: p.n.to_string(),
            reason: format!(
                "a run of {} disks needs about {:.1} GB of memory, {:.1} GB are available",
                p.n,
                need as f64 / 1e9,
                available as f64 / 1e9
            ),
        });
    }
    Ok(())
}

/// The run's starting packing: [`dem_core::packing::random_packing`] after
/// the run's checks: the parameters ([`PackingParams::validate`], as
/// [`Error::Config`] naming the field), and the memory a run of `n` disks
/// needs (about `n` · [`BYTES_PER_DISK`] must be available).
///
/// ```
/// let p = softshear::PackingParams { n: 200, seed: 3, ..Default::default() };
/// let (cell, disks) = softshear::random_packing(&p).unwrap();
/// assert_eq!(disks.len(), 200);
/// assert!((disks.disk_area() / cell.area() - 0.4).abs() < 1e-12);
/// ```
pub fn random_packing(p: &PackingParams) -> Result<(Cell, Particles)> {
    validate(p)?;
    check_memory(p)?;
    packing::random_packing(p).map_err(run_error)
}
