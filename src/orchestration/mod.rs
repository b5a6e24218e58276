//! The orchestration layer, the top of the library: many runs at once.
//! Sweeps ([`sweep`]: specs, plans, tasks, launchers, Slurm arrays,
//! merging) and calibrations against a target table ([`calibrate`]), which
//! evaluate their points as sweeps. Each run goes through the layers below
//! (protocol, analysis, presentation); runs never communicate.

pub mod calibrate;
pub mod sweep;
