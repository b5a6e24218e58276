//! The simulation layer: what one run computes, with no file of its own
//! but its configuration's. From the bottom up (each module uses only
//! those before it): the shear protocol's home ([`shear`]: how the cell is
//! sheared, the strain of a state, the map of a step), the seeded packing
//! ([`packing`]), the jamming criterion ([`jamming`]), the optional
//! predictor of a shear step ([`predictor`]), the configuration
//! ([`config`]), setting its fields by their paths ([`field_path`]) and the lateral stress control of the biaxial test
//! ([`stress_control`]).

pub(crate) mod config;
pub mod field_path;
pub mod jamming;
pub(crate) mod packing;
pub mod predictor;
pub(crate) mod shear;
pub mod stress_control;
