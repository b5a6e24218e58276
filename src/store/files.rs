//! The store's file writes: atomic (temporary file, then rename), with the
//! crash tests' fault points, and CSV logs from typed records.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::csv_text::csv_bytes;
use super::fault;
use crate::error::{Error, Result};

/// Writes `bytes` to `path` atomically, never through a symbolic link it
/// did not make ([`safe_write`]: the workspace's one writer), with the
/// crash tests' fault points (`SOFTSHEAR_FAULT_KILL`).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    safe_write::write_with(path, bytes, |moment| fault::at_write(path, moment))
        .map_err(|e| Error::io(path, e))
}

/// Whether `path` is a temporary file of [`write_atomic`].
pub fn is_temporary(path: &Path) -> bool {
    safe_write::is_temporary(path)
}

/// Removes the temporaries of interrupted writes in `dir`
/// ([`safe_write::remove_temporaries`]: links themselves, never what they
/// point to); returns them. For a directory only this process writes into.
pub fn remove_temporaries_in(dir: &Path) -> Result<Vec<PathBuf>> {
    safe_write::remove_temporaries(dir).map_err(|e| Error::io(dir, e))
}

/// Writes `rows` as CSV atomically, with a header row of the record's
/// field names (in declaration order; none for no rows), unless the file
/// holds exactly that already. Returns whether the file changed.
pub fn write_csv<T: Serialize>(path: &Path, rows: &[T]) -> Result<bool> {
    let bytes = csv_bytes(path, None, rows)?;
    if std::fs::read(path).is_ok_and(|old| old == bytes) {
        return Ok(false);
    }
    write_atomic(path, &bytes)?;
    Ok(true)
}
