//! The simulation layer: what one run computes, with no file of its own
//! but its configuration's. The configuration ([`config`]), the seeded
//! packing ([`packing`]), the optional predictor of a shear step
//! ([`predictor`]), the lateral stress control of the biaxial test
//! ([`stress_control`]) and the jamming criterion ([`jamming`]). The
//! modules stand in this order from the bottom up: each uses only those
//! before it.

pub(crate) mod config;
pub mod jamming;
pub(crate) mod packing;
pub mod predictor;
pub mod stress_control;
