//! The run directory: every relaxed state of a run, written atomically and
//! checked when read.
//!
//! Layout of an output directory:
//!
//! | file | content |
//! |---|---|
//! | `config.json` | the [`RunConfig`](crate::RunConfig) (a resumed run must match it) |
//! | `compression.bin` | checkpoint of the compression (latest accepted state) |
//! | `compression.csv` | one line per compression step |
//! | `states/state_NNNN.bin` | the relaxed state at γ = N Δγ (N = 0 is the compressed state) |
//! | `shear.csv` | one line per stored state |
//! | `run.lock` | the lock; while held, its holder's host, pid and Slurm job ([`RunDir::lock`]) |
//! | `quarantine/` | files a resume could not trust, each with a `.reason` beside it ([`RunDir::quarantine`]) |
//!
//! Files are written to a temporary name and renamed, so a file is either
//! complete or absent. The snapshots are the truth: the CSV logs and
//! `config.json` are derived from them and rewritten to match whenever a
//! run starts ([`audit`]). Every snapshot carries its run's configuration
//! identity and a checksum of its payload ([`snapshot`]).

pub mod audit;
mod csv_text;
mod fault;
mod files;
mod lock;
mod records;
mod run_dir;
pub mod snapshot;

pub use csv_text::field_names;
pub(crate) use csv_text::{csv_bytes, debug, exp, records_csv};
pub use files::{is_temporary, remove_temporaries_in, write_atomic, write_csv};
pub use lock::{LockHolder, LockState, RunLock, host_name};
pub use records::{CompressionRecord, CompressionState, ShearRecord};
pub use run_dir::RunDir;
pub use snapshot::{FORMAT_VERSION, SNAPSHOT_MAGIC, Snapshot, SnapshotHeader, Stage};
