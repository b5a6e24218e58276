//! A finished evaluation, its distance from the target, and the best of
//! a calibration's evaluations.

use super::search::{Observation, Surrogate};
use super::spec::CalibrationSpec;
use crate::analysis::ensemble::MeanError;
use crate::orchestration::sweep::RunNumbers;
use serde_json::Value;

/// One finished evaluation: the knobs, the seed-mean quantities and the
/// distance from the target.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// Its index in the calibration's sequence.
    pub index: usize,
    /// Unit coordinates of the knobs.
    pub x: Vec<f64>,
    /// The knobs' values.
    pub values: Vec<Value>,
    /// Every [`RunNumbers::COLUMNS`] quantity over the seeds (mean ± seed
    /// error).
    pub quantities: Vec<MeanError>,
    /// The distance of the means from the target.
    pub distance: f64,
    /// Its seed error (propagated from the quantities').
    pub distance_err: f64,
    /// What characterises the packing before shear, over the seeds
    /// ([`PACKING_COLUMNS`]): φ, Z, Z without rattlers and the sliding
    /// fraction at γ = 0 (p is the quantity `p0`), and the initial slope
    /// G/p = d(τ/p)/dγ over the first strain step.
    pub packing: Vec<MeanError>,
    /// Seeds that finished.
    pub seeds: usize,
    /// Wall time of its tasks, summed, s.
    pub task_time_s: f64,
}

impl Evaluation {
    /// What the surrogate learns from it.
    pub fn observation(&self) -> Observation {
        Observation {
            x: self.x.clone(),
            distance: self.distance,
        }
    }
}

/// The names of [`Evaluation::packing`], in order.
pub const PACKING_COLUMNS: [&str; 5] = ["phi0", "z0", "z0_nr", "sliding0", "g_over_p"];

/// The distance `D = √(Σ w_k ((q_k − v_k)/t_k)² / Σ w_k)` of `quantities`
/// (seed means, [`RunNumbers::COLUMNS`] order) from `spec`'s target, and
/// its error propagated from the quantities' seed errors; NaN when a
/// target quantity has no value.
///
/// With the paper's table as target (tolerance = value) `D` is
/// [`crate::paper::distance`].
pub fn distance(spec: &CalibrationSpec, quantities: &[MeanError]) -> (f64, f64) {
    let targets = spec.targets();
    let (mut sum, mut wsum, mut grad2) = (0.0, 0.0, 0.0);
    for t in &targets {
        let k = RunNumbers::COLUMNS
            .iter()
            .position(|c| *c == t.quantity)
            .expect("checked by the spec");
        let q = quantities[k];
        let r = (q.mean - t.value) / t.tolerance;
        sum += t.weight * r * r;
        wsum += t.weight;
        grad2 += (t.weight * r / t.tolerance * q.error).powi(2);
    }
    let d = (sum / wsum).sqrt();
    // ∂D/∂q_k = w_k r_k/(t_k W D).
    let err = if d > 0.0 {
        grad2.sqrt() / (wsum * d)
    } else {
        0.0
    };
    (d, err)
}

/// The surrogate of every finished evaluation.
pub fn surrogate(evals: &[Evaluation]) -> Option<Surrogate> {
    Surrogate::fit(
        &evals
            .iter()
            .map(Evaluation::observation)
            .collect::<Vec<_>>(),
    )
}

/// The evaluation the surrogate predicts best (lowest posterior mean of
/// `ln D` among the evaluated points: a noisy minimum is not trusted
/// alone), or the lowest measured distance without a surrogate.
pub fn best(evals: &[Evaluation]) -> Option<&Evaluation> {
    match surrogate(evals) {
        Some(s) => evals
            .iter()
            .filter(|e| e.distance.is_finite())
            .min_by(|a, b| s.predict(&a.x).0.total_cmp(&s.predict(&b.x).0)),
        None => evals
            .iter()
            .filter(|e| e.distance.is_finite())
            .min_by(|a, b| a.distance.total_cmp(&b.distance)),
    }
}
