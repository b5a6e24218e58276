//! Quasi-static steps: an affine deformation of the cell and the disks,
//! then a relaxation to force balance ([`deform_then_relax`]), and the
//! isotropic compression to a target mean overlap ⟨δ⟩ or pressure p built
//! from such steps ([`compression_step`], [`compress_to`]).
//!
//! A quasi-static step maps the cell h → F h and every disk r → F r
//! (radii fixed; `dem_core::System::deform`), optionally prepares the
//! relaxation's starting point (re-referenced springs, a predicted
//! non-affine field: [`deform_prepare_relax`]), and relaxes with any
//! [`Relaxer`]. The affine displacement (F − I) r loads the tangential
//! springs at the relaxation's first force evaluation.
//!
//! ## The compression
//!
//! One step multiplies the packing fraction by 1 + s, s = dφ/φ the
//! relative step: every length scales by λ = 1/√(1 + s) (φ = Σ πR²/A and
//! A → λ² A). With m the target's measure (⟨δ⟩ or p, [`CompressionTarget`])
//! after the relaxation, m* the target and ε the tolerance
//! ([`CompressionParams`]):
//!
//! * m > m*(1 + ε): the step overshot; it is undone (the system is put
//!   back) and the next step is s/2. An overshoot at s ≤ s_min is
//!   [`CompressionError::Overshoot`].
//! * otherwise the step is kept, and the compression is done once
//!   m ≥ m*(1 − ε). A kept state is *jammed* when ⟨δ⟩ > 0 and its
//!   coordination without rattlers Z′ > 2; the next step is then
//!   max(s, s_min), else min(1.5 s, s_max).
//! * once a kept state was jammed (at φ_j, with m_j the measure of the
//!   state the jammed step started from), m grows about linearly in φ, and
//!   the step is at most the extrapolation to the target,
//!
//!   s ≤ (m* − m)/(m′ φ),  m′ = (m − m_j)/(φ − φ_j),
//!
//!   whenever m > m_j and φ > φ_j ([`relative_step`]).
//!
//! Every step is clamped to [s_min, s_max], and more than `max_steps`
//! steps (kept and undone) is [`CompressionError::StepBudget`]. The state
//! between steps is [`CompressionState`]; [`compress_to`] loops until the
//! target is reached.
//!
//! ```
//! use dem_core::packing::{PackingParams, random_packing};
//! use dem_core::{ContactParams, System};
//! use dem_relax::quasistatic::{CompressionParams, CompressionTarget, compress_to};
//! use dem_relax::{Fire, FireParams};
//! let (cell, disks) = random_packing(&PackingParams { n: 100, seed: 2, ..Default::default() }).unwrap();
//! let mut sys = System::new(cell, disks, ContactParams::default(), 0.3).unwrap();
//! let fire = Fire::new(FireParams::default()).unwrap();
//! let params = CompressionParams { target: CompressionTarget::Pressure(1e-2), ..Default::default() };
//! let done = compress_to(&mut sys, &fire, &params).unwrap();
//! let p = sys.stress().pressure;
//! assert!(done.state.done && (p / 1e-2 - 1.0).abs() <= params.tolerance);
//! assert_eq!(done.log.len(), done.state.steps);
//! ```

mod compression;

pub use compression::{
    Compressed, CompressionError, CompressionParams, CompressionRecord, CompressionState,
    CompressionStep, CompressionTarget, compress_to, compression_step, relative_step,
};

use dem_box::{AffineMap, Cell, CellError};
use dem_core::{CoreError, System};

use crate::error::RelaxError;
use crate::relaxer::Relaxer;
use crate::report::RelaxReport;

/// One quasi-static step: deforms `sys` with `map` (any dem-box
/// deformation of the cell, applied affinely to every disk,
/// `System::deform`), then relaxes it with `relaxer`, and returns the
/// relaxation's report.
///
/// A deformation that fails (e.g. a cell that would become degenerate)
/// is [`RelaxError::Deform`], and leaves `sys` unchanged; a relaxation
/// that fails is the relaxer's error (and leaves `sys` where the relaxer
/// stopped).
///
/// ```
/// use dem_box::Cell;
/// use dem_core::{ContactParams, Particles, System, Vector};
/// use dem_relax::quasistatic::deform_then_relax;
/// use dem_relax::{Fire, FireParams, RelaxError};
/// // Two disks 0.07 apart; shrinking the cell by 5 % makes them overlap.
/// let p = Particles::new(vec![Vector::new(2.0, 2.0), Vector::new(4.05, 2.3)], vec![1.0; 2]).unwrap();
/// let mut sys = System::new(Cell::square(10.0).unwrap(), p, ContactParams::default(), 0.3).unwrap();
/// let fire = Fire::new(FireParams::default()).unwrap();
/// let mut by_hand = sys.clone();
/// let report = deform_then_relax(&mut sys, &fire, |c| c.scale(0.95)).unwrap();
/// // The same as the deformation and the relaxation one after the other.
/// by_hand.deform(|c| c.scale(0.95)).unwrap();
/// assert_eq!(fire.relax(&mut by_hand).unwrap(), report);
/// assert_eq!(sys.particles().positions(), by_hand.particles().positions());
/// assert!(report.residuals.force <= 1e-8);
/// // A deformation that cannot be done leaves the system as it was.
/// let bad = deform_then_relax(&mut sys, &fire, |c| c.scale(-1.0));
/// assert!(matches!(bad, Err(RelaxError::Deform(_))));
/// assert_eq!(sys.particles().positions(), by_hand.particles().positions());
/// /// ```
pub fn deform_then_relax<R: Relaxer + ?Sized>(
    sys: &mut System,
    relaxer: &R,
    map: impl FnOnce(&mut Cell) -> Result<AffineMap, CellError>,
) -> Result<RelaxReport, RelaxError> {
    deform_prepare_relax(sys, relaxer, map, |_, _| Ok(()))
}

/// [`deform_then_relax`] with `prepare` run between the deformation and
/// the relaxation, on the deformed system and the map it took: where a
/// protocol sets the relaxation's starting point, e.g. re-references the
/// springs to the mapped branch vectors (`System::rereference_springs`:
/// the affine map then does not load them) or adds a predicted non-affine
/// displacement. An error of `prepare` is [`RelaxError::Deform`] too (and
/// leaves `sys` deformed).
///
/// ```
/// use dem_box::Cell;
/// use dem_core::{ContactParams, Dashpots, Particles, System, Vector};
/// use dem_relax::quasistatic::deform_prepare_relax;
/// use dem_relax::{Fire, FireParams};
/// // Three touching disks; simple shear turns their branch vectors.
/// let at = vec![Vector::new(5.0, 5.0), Vector::new(6.3, 6.3), Vector::new(7.0, 4.6)];
/// let p = Particles::new(at, vec![1.0; 3]).unwrap();
/// let mut sys = System::new(Cell::square(20.0).unwrap(), p, ContactParams::default(), 0.3).unwrap();
/// sys.compute_forces(Dashpots::Off).unwrap();
/// let fire = Fire::new(FireParams::default()).unwrap();
/// let mut by_hand = sys.clone();
/// let mut tilt = None;
/// let report = deform_prepare_relax(&mut sys, &fire, |c| c.simple_shear(0.01), |s, map| {
///     tilt = Some(map.gradient.y_axis.x);
///     s.rereference_springs();
///     Ok(())
/// })
/// .unwrap();
/// assert_eq!(tilt, Some(0.01));
/// by_hand.deform(|c| c.simple_shear(0.01)).unwrap();
/// by_hand.rereference_springs();
/// assert_eq!(fire.relax(&mut by_hand).unwrap(), report);
/// assert_eq!(sys.particles().positions(), by_hand.particles().positions());
/// /// ```
pub fn deform_prepare_relax<R: Relaxer + ?Sized>(
    sys: &mut System,
    relaxer: &R,
    map: impl FnOnce(&mut Cell) -> Result<AffineMap, CellError>,
    prepare: impl FnOnce(&mut System, &AffineMap) -> Result<(), CoreError>,
) -> Result<RelaxReport, RelaxError> {
    let map = sys.deform(map).map_err(RelaxError::Deform)?;
    prepare(sys, &map).map_err(RelaxError::Deform)?;
    relaxer.relax(sys)
}
