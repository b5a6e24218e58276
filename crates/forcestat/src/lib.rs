//! forcestat (crate docs are completed below).

pub mod anisotropy;
pub mod bessel;
pub mod csv;
pub mod error;
pub mod fit_bin;
pub mod fit_joint;
pub mod fourier_fit;
pub mod goodness;
pub mod histogram;
pub mod joint;
mod linalg;
mod optimize;
pub mod quadrature;
pub mod sample;
pub mod stretched_exp;
pub mod synthetic;
pub mod tanh_fit;

pub use anisotropy::{
    FourierAnisotropies, Harmonic, StressInvariants, StressRatioCheck, TensorAnisotropies,
    fourier_anisotropies, quantile_orientations, stress_invariants, stress_ratio_check,
    tensor_anisotropies, tensor_anisotropies_along,
};
pub use bessel::{BesselCurves, BesselForm};
pub use csv::{read_csv, read_csv_file, write_csv, write_csv_file};
pub use error::{ForcestatError, Result};
pub use fit_bin::{
    AngularBinFit, AngularFitOptions, BinFitOptions, StretchedExpErrors, StretchedExpFit,
    fit_angular_bins, fit_angular_bins_slices, fit_stretched_exp,
};
pub use fit_joint::{JointErrors, JointFit, JointFitOptions, fit_joint, fit_joint_slices};
pub use fourier_fit::{BinParameter, HarmonicFit, fit_bin_parameter, fit_harmonic};
pub use goodness::GoodnessOfFit;
pub use histogram::{
    AngleHistogram, AngularBinning, Binning, Histogram, JointHistogram, angle_histogram, histogram,
    joint_histogram, multinomial_sigma,
};
pub use joint::{ImpliedAnisotropies, JointParams};
pub use sample::{Contact, ContactSet, fold_angle};
pub use stretched_exp::{CdfTable, StretchedExp};
pub use tanh_fit::{TanhFit, fit_tanh};
