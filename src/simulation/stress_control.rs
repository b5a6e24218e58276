//! Stress control of the periodic cell: one axis adjusted until its normal
//! stress reaches a target, every trial relaxed (the quasi-static form of
//! YADE's `PeriTriaxController` and MercuryDPM's stress control).
//!
//! ## The servo
//! The x axis is stretched by λ_x = 1 + ε (an affine map of the disks and
//! the cell, [`dem_box::Cell::stretch_axes`]), the state relaxed, and σ_xx
//! measured, until |σ_xx − σ*| ≤ tol σ*. The first correction is Newton's
//! with the affine modulus of the contact network,
//!
//! M = −∂σ_xx/∂ε = (1/A) Σ_c d_c² (k_n n_x⁴ + k_t n_x² n_y²),
//!
//! with the law's tangent stiffnesses of a typical contact
//! (`System::contact_stiffnesses`), an upper bound of the relaxed modulus,
//! so the first steps undershoot and never oscillate; the later ones take
//! the secant modulus of the last two trials. Each ε is bounded by
//! [`MAX_STRAIN_STEP`]. Everything is a pure function of the state, so a
//! run stays bit-identical on any thread count and on resuming.

use dem_core::{Real, System};
use dem_relax::RelaxReport;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The largest strain increment |ε| of one trial: a fraction of the
/// typical overlap over the diameter (10⁻² r̄ over 2 r̄), so that no trial
/// opens or closes contacts wholesale.
pub const MAX_STRAIN_STEP: Real = 2e-3;

/// The target of the servo.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AxisTarget {
    /// The normal stress σ* the x axis is held at (compression positive).
    pub stress: Real,
    /// The relative tolerance: |σ_xx − σ*| ≤ `tolerance` σ*.
    pub tolerance: Real,
    /// The most trials before giving up.
    pub max_trials: usize,
}

/// What the servo did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ServoReport {
    /// Trials (stretches of the x axis, each relaxed) after the first
    /// relaxation.
    pub trials: usize,
    /// σ_xx at the end.
    pub stress: Real,
    /// FIRE (or damped) iterations of every relaxation together.
    pub relax_iterations: usize,
    /// The last relaxation's report.
    pub last: RelaxReport,
}

/// The affine modulus M = (1/A) Σ_c d² (k_n n_x⁴ + k_t n_x² n_y²) of the
/// contacts of `sys` (module docs).
///
/// ```
/// use dem_box::Cell;
/// use dem_core::{ContactParams, Particles, System, Vector};
/// // One contact along x in a 10 × 10 cell: M = d² k_n / A.
/// let p = Particles::new(vec![Vector::new(2.0, 5.0), Vector::new(3.9, 5.0)], vec![1.0; 2]).unwrap();
/// let sys = System::new(Cell::square(10.0).unwrap(), p, ContactParams::default(), 0.3).unwrap();
/// let m = softshear::stress_control::affine_modulus(&sys);
/// assert!((m - 1.9 * 1.9 / 100.0).abs() < 1e-15);
/// ```
pub fn affine_modulus(sys: &System) -> Real {
    let (kn, mut kt) = sys.contact_stiffnesses();
    if sys.params().is_frictionless() {
        kt = 0.0;
    }
    let sum: Real = sys
        .contacts()
        .iter()
        .map(|c| {
            let n = c.normal();
            let (x2, y2) = (n.x * n.x, n.y * n.y);
            c.branch.length_squared() * (kn * x2 * x2 + kt * x2 * y2)
        })
        .sum();
    sum / sys.cell().area()
}

/// Holds σ_xx of `sys` at `target` (module docs): relaxes it with `relax`,
/// then stretches x and relaxes again until σ_xx is within the tolerance.
/// More than `max_trials` trials, or a state that carries no stress, is
/// [`Error::StressControl`].
pub fn hold_x_stress(
    sys: &mut System,
    target: &AxisTarget,
    mut relax: impl FnMut(&mut System) -> Result<RelaxReport>,
    stage: impl Fn() -> String,
) -> Result<ServoReport> {
    let relaxed = relax(sys)?;
    hold_x_stress_from(sys, target, relaxed, relax, stage)
}

/// [`hold_x_stress`] of a `sys` that is relaxed already, by the
/// relaxation that reported `relaxed` (e.g. a quasi-static step's,
/// [`dem_relax::quasistatic::deform_then_relax`]): the servo's trials
/// start from it, and the report counts its iterations.
pub fn hold_x_stress_from(
    sys: &mut System,
    target: &AxisTarget,
    relaxed: RelaxReport,
    mut relax: impl FnMut(&mut System) -> Result<RelaxReport>,
    stage: impl Fn() -> String,
) -> Result<ServoReport> {
    let mut last = relaxed;
    let mut relax_iterations = last.iterations;
    let mut stress = sys.stress().tensor[0][0];
    let mut modulus = affine_modulus(sys);
    let fail = |trials: usize, stress: Real, why: &str| Error::StressControl {
        stage: stage(),
        message: format!(
            "σ_xx = {stress:e} against the target {:e} after {trials} trials: {why}",
            target.stress
        ),
    };
    let mut trials = 0;
    while (stress - target.stress).abs() > target.tolerance * target.stress {
        if trials == target.max_trials {
            return Err(fail(trials, stress, "too many trials"));
        }
        if !(modulus > 0.0 && modulus.is_finite()) {
            return Err(fail(trials, stress, "the packing has no stiffness"));
        }
        let eps = ((stress - target.stress) / modulus).clamp(-MAX_STRAIN_STEP, MAX_STRAIN_STEP);
        sys.deform(|c| c.stretch_axes(1.0 + eps, 1.0))?;
        last = relax(sys)?;
        relax_iterations += last.iterations;
        trials += 1;
        let next = sys.stress().tensor[0][0];
        // The secant modulus of the two last trials, when it is one.
        let secant = (stress - next) / eps;
        if secant > 0.0 && secant.is_finite() {
            modulus = secant;
        }
        stress = next;
    }
    Ok(ServoReport {
        trials,
        stress,
        relax_iterations,
        last,
    })
}
