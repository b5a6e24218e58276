//! The analysis layer: stored states in, numbers out. The pipeline of a
//! run's states ([`pipeline`]: per-state statistics, fits across states),
//! its tables ([`tables`]), the paper's numbers and the distance from them
//! ([`paper`]), anyone's contact CSVs through the same pipeline
//! ([`contact_data`]), seed ensembles ([`ensemble`]) and the states out in
//! other tools' formats ([`export`]). Reads the store and the simulation
//! layer's types; writes only its own files.

pub mod contact_data;
pub mod ensemble;
pub mod export;
pub mod paper;
pub(crate) mod pipeline;
pub mod tables;
