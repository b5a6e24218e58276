//! Calibration: the knobs of a protocol (or material) that bring a run's
//! summary quantities closest to a target table, found by a sequential
//! design over a noisy objective.
//!
//! Every evaluation is a seed ensemble run as an ordinary sweep
//! ([`crate::sweep`]): locally or as Slurm job arrays, resumable task by
//! task. Its quantities are the seed means of [`crate::sweep::RunNumbers`];
//! its distance from the target is
//!
//! `D = √(Σ_k w_k ((q̄_k − v_k)/t_k)² / Σ_k w_k)`,
//!
//! with the target values `v_k`, tolerances `t_k` and weights `w_k` (the
//! paper's table by default, `t_k = v_k`: then `D` is
//! [`crate::paper::distance`]). The search starts with a Latin-hypercube
//! design and goes on by Bayesian optimisation: a Gaussian-process
//! surrogate of `ln D` whose noise term absorbs the seed-to-seed scatter,
//! and expected improvement below the surrogate's best evaluated mean,
//! batches of `q` points by the kriging believer. The sequence is a pure
//! function of the spec and the finished runs, so a calibration killed at
//! any moment continues with the same evaluations when started again.

mod evaluate;
mod evaluation;
#[cfg(feature = "figures")]
mod figures;
mod output;
mod search;
mod spec;

pub use evaluate::{Launcher, Progress, calibrate, evaluation_dir};
pub use evaluation::{Evaluation, PACKING_COLUMNS, best, distance, surrogate};
#[cfg(feature = "figures")]
pub use figures::{calibration_figures, importance};
pub use output::{best_config, write_results, write_table};
pub use search::{Observation, Surrogate, expected_improvement, propose};
pub use spec::{CalibrationSpec, Knob, Scale, TargetQuantity};
