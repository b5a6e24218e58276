//! The sequential design: a space-filling start, then Bayesian
//! optimisation with a Gaussian-process surrogate of the distance that
//! models the seed-to-seed noise (friedrich: squared-exponential kernel,
//! its length, amplitude and the noise fitted to the marginal likelihood),
//! and expected improvement with the kriging believer for batches.
//!
//! Everything is a pure function of the spec and the finished evaluations,
//! so a resumed calibration proposes the same points bit for bit.

use friedrich::gaussian_process::GaussianProcess;
use friedrich::kernel::Gaussian;
use friedrich::prior::ConstantPrior;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::spec::CalibrationSpec;

/// Candidates per proposal on which expected improvement is maximised.
const CANDIDATES: usize = 4096;

/// What the surrogate learns from one finished evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// Unit coordinates of the knobs.
    pub x: Vec<f64>,
    /// The distance (NaN: an evaluation without one, e.g. a failed fit).
    pub distance: f64,
}

/// The surrogate of `ln D` over the unit cube.
pub struct Surrogate {
    gp: GaussianProcess<Gaussian, ConstantPrior>,
}

impl Surrogate {
    /// The surrogate fitted to `obs` (distances as `ln D`; an evaluation
    /// without a distance counts as twice the worst one), or `None` with
    /// fewer than two observations.
    pub fn fit(obs: &[Observation]) -> Option<Surrogate> {
        if obs.len() < 2 {
            return None;
        }
        let worst = obs
            .iter()
            .filter(|o| o.distance.is_finite() && o.distance > 0.0)
            .map(|o| o.distance.ln())
            .fold(f64::NEG_INFINITY, f64::max);
        let worst = if worst.is_finite() { worst } else { 0.0 };
        let y: Vec<f64> = obs
            .iter()
            .map(|o| {
                if o.distance.is_finite() && o.distance > 0.0 {
                    o.distance.ln()
                } else {
                    worst + std::f64::consts::LN_2
                }
            })
            .collect();
        let x: Vec<Vec<f64>> = obs.iter().map(|o| o.x.clone()).collect();
        let mean = y.iter().sum::<f64>() / y.len() as f64;
        let sd = (y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / y.len() as f64).sqrt();
        // The noise's starting value (then fitted): friedrich's default, a
        // tenth of the outputs' spread, with a floor for outputs that are
        // (nearly) all equal; a jitter where the Cholesky factor would fail.
        let build = move || {
            GaussianProcess::builder(x, y)
                .set_kernel(Gaussian::default())
                .set_noise((0.1 * sd).max(1e-3))
                .set_cholesky_epsilon(Some(1e-9))
                .fit_kernel()
                .fit_prior()
                .train()
        };
        // friedrich panics where its linear algebra fails: no surrogate then
        // (the search falls back to a design point).
        let gp = std::panic::catch_unwind(std::panic::AssertUnwindSafe(build)).ok()?;
        Some(Surrogate { gp })
    }

    /// Posterior mean and standard deviation of `ln D` at `x`.
    pub fn predict(&self, x: &[f64]) -> (f64, f64) {
        let (m, v) = self.gp.predict_mean_variance(&vec![x.to_vec()]);
        (m[0], v[0].max(0.0).sqrt())
    }

    /// The fitted noise of `ln D` (the seed-to-seed scatter the surrogate
    /// attributes to one evaluation).
    pub fn noise(&self) -> f64 {
        self.gp.noise
    }
}

/// Expected improvement below `best` of a normal prediction `(mean, sd)`:
/// `(best − μ) Φ(z) + σ φ(z)`, `z = (best − μ)/σ`.
///
/// ```
/// use softshear::calibrate::expected_improvement;
/// // Without uncertainty it is the plain improvement.
/// assert_eq!(expected_improvement(1.0, 0.25, 0.0), 0.75);
/// // At the incumbent it is σ/√(2π).
/// let ei = expected_improvement(0.0, 0.0, 1.0);
/// assert!((ei - 1.0 / (2.0 * std::f64::consts::PI).sqrt()).abs() < 1e-15);
/// ```
pub fn expected_improvement(best: f64, mean: f64, sd: f64) -> f64 {
    if sd <= 0.0 {
        return (best - mean).max(0.0);
    }
    let z = (best - mean) / sd;
    let cdf = 0.5 * libm::erfc(-z / std::f64::consts::SQRT_2);
    let pdf = (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
    (best - mean) * cdf + sd * pdf
}

/// A Latin-hypercube design of `n` points in `dim` dimensions, with
/// discrete knobs snapped to their choices.
fn latin_hypercube(spec: &CalibrationSpec, n: usize, rng: &mut ChaCha8Rng) -> Vec<Vec<f64>> {
    let dim = spec.knobs.len();
    let mut cols: Vec<Vec<f64>> = (0..dim)
        .map(|_| {
            let mut c: Vec<f64> = (0..n)
                .map(|i| (i as f64 + rng.random::<f64>()) / n as f64)
                .collect();
            for i in (1..n).rev() {
                c.swap(i, rng.random_range(0..=i));
            }
            c
        })
        .collect();
    (0..n)
        .map(|i| {
            spec.knobs
                .iter()
                .zip(&mut cols)
                .map(|(k, c)| k.snap(c[i]))
                .collect()
        })
        .collect()
}

/// The unit points of evaluations `first .. first + count`, given the
/// finished evaluations `obs` (those before `first`): the initial design's
/// points while it lasts, then each point the maximiser of expected
/// improvement of `ln D` over seeded candidates, the batch's earlier points
/// added at their predicted mean (kriging believer) so that a batch
/// spreads out.
pub fn propose(
    spec: &CalibrationSpec,
    obs: &[Observation],
    first: usize,
    count: usize,
) -> Vec<Vec<f64>> {
    let initial = spec.initial_design();
    let mut design_rng = ChaCha8Rng::seed_from_u64(spec.design_seed);
    let design = latin_hypercube(spec, initial, &mut design_rng);
    let mut believed: Vec<Observation> = obs.to_vec();
    let mut out = Vec::with_capacity(count);
    for e in first..first + count {
        // One fit per point serves the proposal and the believer.
        let surrogate = Surrogate::fit(&believed);
        let x = if e < initial {
            design[e].clone()
        } else {
            match &surrogate {
                Some(s) => maximise_ei(spec, s, &believed, e),
                None => {
                    let mut rng = ChaCha8Rng::seed_from_u64(spec.design_seed ^ (e as u64 + 1));
                    latin_hypercube(spec, 1, &mut rng).remove(0)
                }
            }
        };
        // The kriging believer: the point at its predicted distance.
        let distance = surrogate.map_or(f64::NAN, |s| s.predict(&x).0.exp());
        believed.push(Observation {
            x: x.clone(),
            distance,
        });
        out.push(x);
    }
    out
}

/// The candidate of largest expected improvement below the best predicted
/// `ln D` at an evaluated point (the noisy incumbent).
fn maximise_ei(spec: &CalibrationSpec, s: &Surrogate, obs: &[Observation], e: usize) -> Vec<f64> {
    let best = obs
        .iter()
        .map(|o| s.predict(&o.x).0)
        .fold(f64::INFINITY, f64::min);
    let mut rng = ChaCha8Rng::seed_from_u64(spec.design_seed.wrapping_mul(0x9e37_79b9) ^ e as u64);
    let candidates = latin_hypercube(spec, CANDIDATES, &mut rng);
    let mut top = (f64::NEG_INFINITY, candidates[0].clone());
    for c in candidates {
        let (m, sd) = s.predict(&c);
        let ei = expected_improvement(best, m, sd);
        if ei > top.0 {
            top = (ei, c);
        }
    }
    top.1
}
