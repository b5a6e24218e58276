//! The shear protocol's one home: how the cell is sheared
//! ([`ShearProtocol`]: pure shear, simple shear with Lees–Edwards flips,
//! or the biaxial test), the strain of state k (γ = k Δγ,
//! [`state_strain`]; the cell's own (1 − a²)/(2a) under pure shear,
//! [`ShearProtocol::strain_of`]) and the affine map of every shear step
//! ([`ShearProtocol::step_map`]), which the protocol deforms the cell with
//! and the predictor maps the previous state with.

use dem_box::{AffineMap, Cell, CellError, aspect_from_strain};
use serde::{Deserialize, Serialize};

use crate::error::{Result, invalid};

/// The nominal strain of shear state `step` under steps of `dgamma`:
/// γ = k Δγ.
///
/// ```
/// assert_eq!(softshear::state_strain(3, 0.5), 1.5);
/// ```
pub fn state_strain(step: usize, dgamma: f64) -> f64 {
    step as f64 * dgamma
}

/// How the cell is sheared at constant area, step by step
/// ([`ShearParams::protocol`](crate::ShearParams::protocol)).
///
/// In a file: `protocol = "pure-shear"` (the default, left out of the
/// JSON), `"simple-shear"`, `"biaxial"` (its defaults), or
/// `protocol = { biaxial = { tolerance = 1e-3 } }` (with `lateral_stress`
/// to set σ_xx). The enum is open
/// (`#[non_exhaustive]`, and only `PartialEq`): variants may carry
/// parameters.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum ShearProtocol {
    /// Pure shear (default): the cell's aspect ratio a = L_y/L_x decreases
    /// from 1 with γ = (1 − a²)/(2a), y the compressed axis; state k is at
    /// the aspect ratio of γ = k Δγ
    /// ([`dem_box::Cell::pure_shear_to_aspect`]).
    #[default]
    PureShear,
    /// Simple shear along x: every step tilts the cell by Δγ L_y
    /// ([`dem_box::Cell::simple_shear`], F = [[1, Δγ], [0, 1]]); when the
    /// tilt leaves [−L_x/2, L_x/2] the cell flips to the equivalent
    /// Lees–Edwards cell (tilt − L_x) and the contacts keep their history.
    /// The strain of state k is γ = k Δγ, the accumulated tilt over L_y
    /// (the current tilt over L_y is γ modulo the flips). The strain rate
    /// compresses most along (1, −1), at −45° from x.
    SimpleShear,
    /// A biaxial test at constant lateral stress (YADE's
    /// `PeriTriaxController`, quasi-static): state k has
    /// L_y = L_y⁰ (1 − k Δγ) (strain-controlled, y the compressed axis),
    /// and L_x is adjusted, every trial relaxed, until
    /// |σ_xx − σ*| ≤ `tolerance` σ* ([`crate::stress_control`]). The
    /// strain of state k is the axial strain γ = k Δγ.
    Biaxial {
        /// σ* (compression positive). `None` (default): the pressure of
        /// state 0, a confining pressure.
        /// (Always written: snapshots store the protocol in bincode,
        /// which cannot skip a field.)
        #[serde(default)]
        lateral_stress: Option<f64>,
        /// The relative tolerance on σ_xx. Default 1e-3.
        #[serde(default = "default_servo_tolerance")]
        tolerance: f64,
    },
}

/// [`ShearProtocol`] as it is stored: the variants as serde derives them
/// (in a snapshot, bincode, which has no untagged forms).
#[derive(Deserialize)]
#[serde(rename_all = "kebab-case")]
enum StoredProtocol {
    PureShear,
    SimpleShear,
    Biaxial {
        #[serde(default)]
        lateral_stress: Option<f64>,
        #[serde(default = "default_servo_tolerance")]
        tolerance: f64,
    },
}

impl From<StoredProtocol> for ShearProtocol {
    fn from(p: StoredProtocol) -> ShearProtocol {
        match p {
            StoredProtocol::PureShear => ShearProtocol::PureShear,
            StoredProtocol::SimpleShear => ShearProtocol::SimpleShear,
            StoredProtocol::Biaxial {
                lateral_stress,
                tolerance,
            } => ShearProtocol::Biaxial {
                lateral_stress,
                tolerance,
            },
        }
    }
}

/// In text (files, sweeps) a protocol is also its bare name: `"biaxial"`
/// is the biaxial test with its defaults ([`ShearProtocol::BIAXIAL`]).
impl<'de> Deserialize<'de> for ShearProtocol {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        if !d.is_human_readable() {
            return StoredProtocol::deserialize(d).map(ShearProtocol::from);
        }
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Text {
            Name(String),
            Table(StoredProtocol),
        }
        match Text::deserialize(d)? {
            Text::Table(p) => Ok(p.into()),
            Text::Name(name) => match name.as_str() {
                "pure-shear" => Ok(ShearProtocol::PureShear),
                "simple-shear" => Ok(ShearProtocol::SimpleShear),
                "biaxial" => Ok(ShearProtocol::BIAXIAL),
                other => Err(serde::de::Error::unknown_variant(
                    other,
                    &["pure-shear", "simple-shear", "biaxial"],
                )),
            },
        }
    }
}

/// The default relative tolerance of the biaxial servo.
fn default_servo_tolerance() -> f64 {
    1e-3
}

impl ShearProtocol {
    /// The biaxial test at the pressure of state 0 with the default
    /// tolerance.
    pub const BIAXIAL: ShearProtocol = ShearProtocol::Biaxial {
        lateral_stress: None,
        tolerance: 1e-3,
    };

    /// Whether this is the default, [`ShearProtocol::PureShear`] (which the
    /// JSON of a configuration leaves out).
    pub fn is_pure_shear(&self) -> bool {
        *self == ShearProtocol::PureShear
    }

    /// The protocol's name in files and on the command line.
    ///
    /// ```
    /// assert_eq!(softshear::ShearProtocol::SimpleShear.name(), "simple-shear");
    /// ```
    pub fn name(&self) -> &'static str {
        match self {
            ShearProtocol::PureShear => "pure-shear",
            ShearProtocol::SimpleShear => "simple-shear",
            ShearProtocol::Biaxial { .. } => "biaxial",
        }
    }

    /// The direction the strain rate shortens most, degrees from x: 90
    /// (the y axis) for pure shear, −45 for simple shear with Δγ > 0. The
    /// analysis reports the major principal stress's angle from it
    /// ([`crate::StateAnalysis::axis_rotation_deg`]).
    pub fn compression_axis_deg(&self) -> f64 {
        match self {
            ShearProtocol::PureShear | ShearProtocol::Biaxial { .. } => 90.0,
            ShearProtocol::SimpleShear => -45.0,
        }
    }

    /// Whether the analysis measures orientations from each state's own
    /// major principal stress axis (simple shear, whose principal axes
    /// rotate with the strain) rather than from the fixed compression axis
    /// y (pure shear).
    pub fn rotating_frame(&self) -> bool {
        match self {
            ShearProtocol::PureShear | ShearProtocol::Biaxial { .. } => false,
            ShearProtocol::SimpleShear => true,
        }
    }
}

impl ShearProtocol {
    /// The strain γ of a state in `cell` under steps of `dgamma`:
    /// k Δγ ([`state_strain`]) for state k of simple shear or the biaxial
    /// test (`shear_state` = `Some(k)`), otherwise the cell's pure-shear
    /// strain (1 − a²)/(2a) (every state of pure shear, and the
    /// compression's states of every protocol, whose square cell has
    /// γ = 0).
    pub fn strain_of(&self, dgamma: f64, shear_state: Option<usize>, cell: &Cell) -> f64 {
        match (self, shear_state) {
            (ShearProtocol::SimpleShear | ShearProtocol::Biaxial { .. }, Some(k)) => {
                state_strain(k, dgamma)
            }
            _ => cell.pure_shear_strain(),
        }
    }

    /// The affine map of shear step `step` (steps of `dgamma`) from the
    /// cell of state `step − 1`: for pure shear at constant area to the
    /// aspect ratio of γ = step · Δγ, for simple shear the tilt by Δγ L_y
    /// (with the Lees–Edwards flip, if any, that [`Cell::simple_shear`]
    /// reports), for the biaxial test the axial step L_y ∝ 1 − step · Δγ
    /// only (its servo then adjusts L_x). The protocol deforms with it,
    /// and the predictor maps state k−1 with it (not under biaxial
    /// loading, which rejects predictors).
    pub fn step_map(
        &self,
        dgamma: f64,
        step: usize,
        cell: &mut Cell,
    ) -> Result<AffineMap, CellError> {
        match self {
            ShearProtocol::PureShear => {
                let gamma = state_strain(step, dgamma);
                cell.pure_shear_to_aspect(aspect_from_strain(gamma))
            }
            ShearProtocol::SimpleShear => cell.simple_shear(dgamma),
            // The axial step only: the servo then adjusts L_x.
            ShearProtocol::Biaxial { .. } => {
                let d = dgamma;
                let lambda = (1.0 - step as f64 * d) / (1.0 - (step as f64 - 1.0) * d);
                cell.stretch_axes(1.0, lambda)
            }
        }
    }
}

impl ShearProtocol {
    /// Checks the protocol's own fields and γ_max against what the
    /// protocol can reach (and that a biaxial test has no predictor: `predictor_scale`).
    pub(crate) fn validate(&self, gamma_max: f64, predictor_scale: Option<f64>) -> Result<()> {
        match *self {
            // a = √(1 + γ²) − γ: from 1 down to 0.41 at γ = 1.
            ShearProtocol::PureShear => {
                if !(0.0..1.0).contains(&gamma_max) {
                    return invalid("shear.gamma_max", gamma_max, "must be in [0, 1)");
                }
            }
            // Lees–Edwards flips keep the cell reduced at any strain.
            ShearProtocol::SimpleShear => {
                if !(gamma_max >= 0.0 && gamma_max.is_finite()) {
                    return invalid("shear.gamma_max", gamma_max, "must be finite and ≥ 0");
                }
            }
            // L_y = L_y⁰ (1 − γ): at most half the cell's height.
            ShearProtocol::Biaxial {
                lateral_stress,
                tolerance,
            } => {
                if !(0.0..=0.5).contains(&gamma_max) {
                    return invalid(
                        "shear.gamma_max",
                        gamma_max,
                        "must be in [0, 0.5] for biaxial",
                    );
                }
                if !(tolerance > 0.0 && tolerance < 0.1) {
                    return invalid(
                        "shear.protocol.biaxial.tolerance",
                        tolerance,
                        "must be in (0, 0.1)",
                    );
                }
                if let Some(p) = lateral_stress
                    && !(p > 0.0 && p.is_finite())
                {
                    return invalid(
                        "shear.protocol.biaxial.lateral_stress",
                        p,
                        "must be positive and finite",
                    );
                }
                if let Some(scale) = predictor_scale {
                    return invalid(
                        "shear.predictor",
                        scale,
                        "a predictor needs the step's affine map, which the biaxial servo changes",
                    );
                }
            }
        }
        Ok(())
    }
}
