//! The isotropic compression to a target ⟨δ⟩ or p, step by step (the
//! algorithm: the parent module's docs).

use dem_core::System;
use serde::{Deserialize, Serialize};

use super::deform_then_relax;
use crate::error::RelaxError;
use crate::relaxer::Relaxer;
use crate::report::RelaxReport;

/// What a compression aims at: the mean normal overlap or the pressure of
/// the relaxed state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CompressionTarget {
    /// Mean normal overlap ⟨δ⟩ over the contacts, in units of r̄.
    MeanOverlap(f64),
    /// Pressure p = (σ_xx + σ_yy)/2, compression positive, in units of
    /// k_n (the stress-controlled isotropic compression of YADE's and
    /// MercuryDPM's protocols).
    Pressure(f64),
}

impl CompressionTarget {
    /// The target value m*.
    pub fn value(&self) -> f64 {
        match *self {
            CompressionTarget::MeanOverlap(v) | CompressionTarget::Pressure(v) => v,
        }
    }

    /// What the target is on, for messages: `⟨δ⟩` or `p`.
    pub fn name(&self) -> &'static str {
        match self {
            CompressionTarget::MeanOverlap(_) => "⟨δ⟩",
            CompressionTarget::Pressure(_) => "p",
        }
    }

    /// The target's measure m of a state with mean overlap ⟨δ⟩ =
    /// `mean_overlap` and pressure p = `pressure`: one of the two.
    ///
    /// ```
    /// use dem_relax::quasistatic::CompressionTarget;
    /// assert_eq!(CompressionTarget::MeanOverlap(1e-2).measure(3e-3, 2e-4), 3e-3);
    /// assert_eq!(CompressionTarget::Pressure(1e-3).measure(3e-3, 2e-4), 2e-4);
    /// ```
    pub fn measure(&self, mean_overlap: f64, pressure: f64) -> f64 {
        match self {
            CompressionTarget::MeanOverlap(_) => mean_overlap,
            CompressionTarget::Pressure(_) => pressure,
        }
    }

    /// The measure m of the current state of `sys`
    /// (`System::summary`).
    pub fn measure_of(&self, sys: &System) -> f64 {
        let s = sys.summary();
        self.measure(s.mean_overlap, s.stress.pressure)
    }
}

/// The parameters of a compression (the parent module's docs give the
/// algorithm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CompressionParams {
    /// The target m*. Default ⟨δ⟩ = 1e-2 r̄.
    pub target: CompressionTarget,
    /// The accepted relative deviation ε from the target: done once
    /// m ≥ m*(1 − ε), overshot when m > m*(1 + ε). In (0, 1); default
    /// 0.02.
    pub tolerance: f64,
    /// The first relative step s₀ = dφ/φ. Default 0.01.
    pub initial_step: f64,
    /// The largest relative step s_max. Default 0.02.
    pub max_step: f64,
    /// The smallest relative step s_min: an overshoot at it is an error.
    /// Default 1e-7.
    pub min_step: f64,
    /// The most steps (kept and undone) before
    /// [`CompressionError::StepBudget`]. Default 200.
    pub max_steps: usize,
}

impl Default for CompressionParams {
    fn default() -> Self {
        CompressionParams {
            target: CompressionTarget::MeanOverlap(1e-2),
            tolerance: 0.02,
            initial_step: 0.01,
            max_step: 0.02,
            min_step: 1e-7,
            max_steps: 200,
        }
    }
}

impl CompressionParams {
    /// Checks the parameters: m* positive and finite, ε in (0, 1),
    /// 0 < s_min ≤ s₀ ≤ s_max finite, `max_steps` ≥ 1.
    ///
    /// ```
    /// use dem_relax::quasistatic::{CompressionError, CompressionParams};
    /// assert!(CompressionParams::default().validate().is_ok());
    /// let p = CompressionParams { min_step: 0.05, ..Default::default() };
    /// assert!(matches!(p.validate(), Err(CompressionError::InvalidParameter { name: "min_step", .. })));
    /// ```
    pub fn validate(&self) -> Result<(), CompressionError> {
        let bad = |name, value, reason| {
            Err(CompressionError::InvalidParameter {
                name,
                value,
                reason,
            })
        };
        let target = self.target.value();
        if !(target > 0.0 && target.is_finite()) {
            return bad("target", target, "must be positive and finite");
        }
        if !(self.tolerance > 0.0 && self.tolerance < 1.0) {
            return bad("tolerance", self.tolerance, "must be in (0, 1)");
        }
        if !(self.min_step > 0.0 && self.min_step <= self.initial_step) {
            return bad(
                "min_step",
                self.min_step,
                "need 0 < min_step ≤ initial_step",
            );
        }
        if !(self.initial_step <= self.max_step && self.max_step.is_finite()) {
            return bad(
                "max_step",
                self.max_step,
                "need initial_step ≤ max_step, finite",
            );
        }
        if self.max_steps == 0 {
            return bad("max_steps", 0.0, "must be at least 1");
        }
        Ok(())
    }

    /// Whether a measure m overshoots the target: m > m*(1 + ε).
    fn overshoots(&self, measure: f64) -> bool {
        measure > self.target.value() * (1.0 + self.tolerance)
    }

    /// Whether a measure m reaches the target: m ≥ m*(1 − ε).
    fn reaches(&self, measure: f64) -> bool {
        measure >= self.target.value() * (1.0 - self.tolerance)
    }
}

/// A compression's state between steps: what the next step needs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct CompressionState {
    /// Steps tried so far (kept and undone).
    pub steps: usize,
    /// The relative step s to try next (before the extrapolation and the
    /// clamp of [`relative_step`]). Positive; the default state has 0 and
    /// is no start: use [`CompressionState::new`].
    pub next_step: f64,
    /// The last kept jammed state's (φ_j, m_j): the packing fraction the
    /// step started from and the measure of that state, for the
    /// extrapolation.
    pub last_jammed: Option<(f64, f64)>,
    /// Whether the target is reached.
    pub done: bool,
}

impl CompressionState {
    /// The state before the first step: s = s₀.
    pub fn new(params: &CompressionParams) -> CompressionState {
        CompressionState {
            next_step: params.initial_step,
            ..Default::default()
        }
    }
}

/// One compression step, as a log records it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CompressionRecord {
    /// Step number (accepted and rejected steps count).
    pub step: usize,
    /// Packing fraction φ after the step.
    pub packing_fraction: f64,
    /// Relative step dφ/φ tried.
    pub relative_step: f64,
    /// Pressure after relaxation.
    pub pressure: f64,
    /// Coordination number Z over all disks.
    pub z: f64,
    /// Coordination number without rattlers.
    pub z_without_rattlers: f64,
    /// Mean overlap ⟨δ⟩.
    pub mean_overlap: f64,
    /// Relaxation iterations.
    pub iterations: usize,
    /// Whether the step was kept (false: overshot the target, undone).
    pub accepted: bool,
}

impl CompressionRecord {
    /// The measure m of `target` of the step's relaxed state.
    pub fn measure(&self, target: &CompressionTarget) -> f64 {
        target.measure(self.mean_overlap, self.pressure)
    }
}

/// What one compression step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CompressionStep {
    /// Its record ([`CompressionRecord::accepted`]: whether it was kept).
    pub record: CompressionRecord,
    /// The relaxation of the compressed state (of the undone state, for a
    /// step that was not kept).
    pub report: RelaxReport,
}

/// What [`compress_to`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct Compressed {
    /// The final state ([`CompressionState::done`]).
    pub state: CompressionState,
    /// Every step tried.
    pub log: Vec<CompressionRecord>,
    /// The relaxation of the last kept step (`None` if the start was at
    /// the target already).
    pub report: Option<RelaxReport>,
}

/// Why a compression failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CompressionError {
    /// A parameter (or the state's next step) is invalid.
    #[error("compression parameter `{name}` = {value} is invalid: {reason}")]
    InvalidParameter {
        /// Which parameter.
        name: &'static str,
        /// The value given.
        value: f64,
        /// Why.
        reason: &'static str,
    },
    /// A step was asked of a compression that is done.
    #[error("the compression reached its target after {steps} steps: no step is left to do")]
    AlreadyDone {
        /// Steps it took.
        steps: usize,
    },
    /// `max_steps` steps were tried without reaching the target.
    #[error(
        "did not reach {name} = {value} within max_steps = {max_steps} steps ({name} = {reached:.4e} at φ = {packing_fraction:.6})",
        name = .target.name(),
        value = .target.value()
    )]
    StepBudget {
        /// Steps tried.
        steps: usize,
        /// The budget.
        max_steps: usize,
        /// The target.
        target: CompressionTarget,
        /// The measure m of the current state.
        reached: f64,
        /// Its packing fraction φ.
        packing_fraction: f64,
    },
    /// The smallest step overshot the target.
    #[error(
        "cannot approach {name} = {value}: reached {reached:.4e} at the smallest step dφ/φ = min_step = {min_step:e}",
        name = .target.name(),
        value = .target.value()
    )]
    Overshoot {
        /// The step that overshot.
        step: usize,
        /// The target.
        target: CompressionTarget,
        /// The measure m it reached.
        reached: f64,
        /// s_min.
        min_step: f64,
    },
    /// The start is past the target already: a compression cannot lower
    /// its measure.
    #[error(
        "the packing is past the target already: {name} = {reached:.4e} > {value} (1 + {tolerance})",
        name = .target.name(),
        value = .target.value()
    )]
    PastTarget {
        /// The target.
        target: CompressionTarget,
        /// The measure m of the start.
        reached: f64,
        /// ε.
        tolerance: f64,
    },
    /// A step's deformation or relaxation failed.
    #[error("compression step {step}: {source}")]
    Relax {
        /// The step.
        step: usize,
        /// The relaxer's error ([`RelaxError::Deform`] for the
        /// deformation).
        #[source]
        source: RelaxError,
    },
}

/// The relative step s = dφ/φ the next step of `state` takes from `sys`:
/// [`CompressionState::next_step`], once a kept state was jammed at most
/// the linear extrapolation of m(φ) to the target (the parent module's
/// docs), clamped to [s_min, s_max].
pub fn relative_step(params: &CompressionParams, state: &CompressionState, sys: &System) -> f64 {
    let phi0 = sys.packing_fraction();
    let mut rel = state.next_step;
    // Once jammed, ⟨δ⟩ grows about linearly in φ: aim at the target.
    if let Some((phi_j, delta_j)) = state.last_jammed {
        let delta_now = params.target.measure_of(sys);
        if delta_now > 0.0 && phi0 > phi_j && delta_now > delta_j {
            let slope = (delta_now - delta_j) / (phi0 - phi_j);
            rel = rel.min((params.target.value() - delta_now) / slope / phi0);
        } else if delta_now > 0.0 && delta_now < params.target.value() {
            rel = rel.min(params.max_step);
        }
    }
    rel.clamp(params.min_step, params.max_step)
}

/// One compression step of `sys` (the parent module's docs): compresses
/// by [`relative_step`], relaxes with `relaxer`, and keeps the state, or
/// (past the target) puts `sys` back as it was. `state` is updated;
/// `measure` is the target's measure m of `sys` as it stands
/// ([`CompressionTarget::measure_of`], or as recorded when the state was
/// stored), which the extrapolation remembers of the state a jammed step
/// started from.
///
/// Errors: invalid parameters or state, a state that is done, the step
/// budget spent ([`CompressionError::StepBudget`], checked before the
/// step), an overshoot at s_min, a failed deformation or relaxation; on
/// every error `sys` and `state` are left as they were.
///
/// ```
/// use dem_box::Cell;
/// use dem_core::{ContactParams, Particles, System, Vector};
/// use dem_relax::quasistatic::{CompressionParams, CompressionState, compression_step};
/// use dem_relax::{Fire, FireParams};
/// let at = (0..16).map(|k| Vector::new(1.0 + 2.5 * (k % 4) as f64, 1.0 + 2.5 * (k / 4) as f64)).collect();
/// let mut sys = System::new(Cell::square(10.0).unwrap(), Particles::new(at, vec![1.0; 16]).unwrap(), ContactParams::default(), 0.3).unwrap();
/// let params = CompressionParams::default();
/// let mut state = CompressionState::new(&params);
/// let phi = sys.packing_fraction();
/// let step = compression_step(&mut sys, &Fire::new(FireParams::default()).unwrap(), &params, &mut state, 0.0).unwrap();
/// // Kept (no contact yet): φ grew by 1 % and the next step is 1.5 times larger.
/// assert!(step.record.accepted && step.record.mean_overlap == 0.0);
/// assert!((sys.packing_fraction() / phi - 1.01).abs() < 1e-12);
/// assert_eq!(state.steps, 1);
/// assert!((state.next_step - 0.015).abs() < 1e-17);
/// ```
pub fn compression_step<R: Relaxer + ?Sized>(
    sys: &mut System,
    relaxer: &R,
    params: &CompressionParams,
    state: &mut CompressionState,
    measure: f64,
) -> Result<CompressionStep, CompressionError> {
    params.validate()?;
    if state.done {
        return Err(CompressionError::AlreadyDone { steps: state.steps });
    }
    if !(state.next_step > 0.0 && state.next_step.is_finite()) {
        return Err(CompressionError::InvalidParameter {
            name: "next_step",
            value: state.next_step,
            reason: "the state's next step must be positive and finite",
        });
    }
    if state.steps >= params.max_steps {
        return Err(CompressionError::StepBudget {
            steps: state.steps,
            max_steps: params.max_steps,
            target: params.target,
            reached: measure,
            packing_fraction: sys.packing_fraction(),
        });
    }
    let phi0 = sys.packing_fraction();
    let rel = relative_step(params, state, sys);
    let step = state.steps + 1;
    let before = sys.clone();
    // φ → φ(1 + rel): lengths scale by 1/√(1 + rel).
    let report = match deform_then_relax(sys, relaxer, |cell| cell.scale(1.0 / (1.0 + rel).sqrt()))
    {
        Ok(report) => report,
        Err(source) => {
            *sys = before;
            return Err(CompressionError::Relax { step, source });
        }
    };
    let s = sys.summary();
    let reached = params.target.measure(s.mean_overlap, s.stress.pressure);
    let overshoot = params.overshoots(reached);
    let record = CompressionRecord {
        step,
        packing_fraction: sys.packing_fraction(),
        relative_step: rel,
        pressure: s.stress.pressure,
        z: s.coordination.z,
        z_without_rattlers: s.coordination.z_without_rattlers,
        mean_overlap: s.mean_overlap,
        iterations: report.iterations,
        accepted: !overshoot,
    };
    if overshoot {
        *sys = before;
        if rel <= params.min_step {
            return Err(CompressionError::Overshoot {
                step,
                target: params.target,
                reached,
                min_step: params.min_step,
            });
        }
        // Undone: retry from the previous state with half the step.
        state.next_step = 0.5 * rel;
    } else {
        let jammed = s.mean_overlap > 0.0 && s.coordination.z_without_rattlers > 2.0;
        if jammed {
            state.last_jammed = Some((phi0, measure));
        }
        state.done = params.reaches(reached);
        state.next_step = if jammed {
            rel.max(params.min_step)
        } else {
            (1.5 * rel).min(params.max_step)
        };
    }
    state.steps = step;
    Ok(CompressionStep { record, report })
}

/// Compresses `sys` (relaxed, e.g. a random packing after one relaxation)
/// to the target of `params` with `relaxer`, step by step
/// ([`compression_step`], from [`CompressionState::new`], the start's
/// measure taken from `sys`). A start within the tolerance of the target
/// is done without a step; one past it is
/// [`CompressionError::PastTarget`].
///
/// ```
/// use dem_core::packing::{PackingParams, random_packing};
/// use dem_core::{ContactParams, System};
/// use dem_relax::quasistatic::{
///     CompressionError, CompressionParams, CompressionTarget, compress_to, compression_step,
/// };
/// use dem_relax::{Fire, FireParams};
/// let (cell, disks) = random_packing(&PackingParams { n: 100, seed: 4, ..Default::default() }).unwrap();
/// let mut sys = System::new(cell, disks, ContactParams::default(), 0.3).unwrap();
/// let fire = Fire::new(FireParams::default()).unwrap();
/// let params = CompressionParams::default(); // ⟨δ⟩ → 1e-2 within 2 %
/// let done = compress_to(&mut sys, &fire, &params).unwrap();
/// let overlap = sys.summary().mean_overlap;
/// assert!((overlap / 1e-2 - 1.0).abs() <= 0.02);
/// assert_eq!(done.log.last().unwrap().mean_overlap, overlap);
/// // Done: another step is an error, and so is a target below the state.
/// let step = compression_step(&mut sys, &fire, &params, &mut done.state.clone(), overlap);
/// assert!(matches!(step, Err(CompressionError::AlreadyDone { .. })));
/// let lower = CompressionParams { target: CompressionTarget::MeanOverlap(1e-3), ..params };
/// assert!(matches!(compress_to(&mut sys, &fire, &lower), Err(CompressionError::PastTarget { .. })));
/// ```
pub fn compress_to<R: Relaxer + ?Sized>(
    sys: &mut System,
    relaxer: &R,
    params: &CompressionParams,
) -> Result<Compressed, CompressionError> {
    params.validate()?;
    let mut state = CompressionState::new(params);
    let mut measure = params.target.measure_of(sys);
    if params.overshoots(measure) {
        return Err(CompressionError::PastTarget {
            target: params.target,
            reached: measure,
            tolerance: params.tolerance,
        });
    }
    state.done = params.reaches(measure);
    let mut log = Vec::new();
    let mut report = None;
    while !state.done {
        let step = compression_step(sys, relaxer, params, &mut state, measure)?;
        log.push(step.record);
        if step.record.accepted {
            measure = step.record.measure(&params.target);
            report = Some(step.report);
        }
    }
    Ok(Compressed { state, log, report })
}
