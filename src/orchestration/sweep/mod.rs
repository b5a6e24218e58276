//! Sweeps and ensembles: every run of a sweep (seeds × any configuration
//! fields) is an independent, resumable task in its own run directory, run
//! here (`sweep local`), by a Slurm job array, or by the ranks of a parallel
//! launcher, and pooled afterwards with seed-to-seed errors.
//!
//! A sweep directory holds:
//!
//! | file | content |
//! |---|---|
//! | `spec.toml` | a copy of the spec it was planned from ([`SweepSpec`]) |
//! | `sweep.json` | every task: index, point, seed, axis values, full configuration, run directory ([`SweepPlan`]) |
//! | `tasks/task_NNNN/` | a run directory ([`crate::store`]) plus `result.json` ([`TaskResult`]) or `failed.json` |
//! | `sweep.sbatch`, `logs/` | the Slurm job array and one log per array task |
//! | `merged/` | `runs.csv`, `points.csv`, `summary.json`, `figures/` ([`merge_sweep`]) |
//!
//! Runs are pure functions of their configuration (seed included), so tasks
//! never communicate and may run in any order, on any machine, with any
//! number of threads: the merged tables are the same bit for bit (all but
//! the wall-time column).

#[cfg(feature = "figures")]
mod figures;
mod launch;
mod local;
pub(crate) mod merge;
mod numbers;
mod plan;
mod slurm;
mod spec;
mod summary;
mod task;

pub use launch::{Assignment, RANK_VARIABLES, assignment};
pub use local::{LocalOptions, LocalReport, run_local, threads_per_job};
pub use merge::{MergeReport, merge_sweep};
pub use numbers::{FIT_RANGES, RangeNumbers, RunNumbers};
pub use plan::{SWEEP_FORMAT, SweepPlan, TaskPlan, plan_sweep, task_dir};
pub use slurm::{SbatchOptions, array_ranges, sbatch_script, submit, write_sbatch};
pub use spec::{Combine, SweepAxis, SweepPoint, SweepSpec};
pub use summary::{MergeSummary, PointSummary, PooledNumber, value_text};
pub use task::{TaskDir, TaskFailure, TaskOutcome, TaskResult, TaskStatus, run_task};
