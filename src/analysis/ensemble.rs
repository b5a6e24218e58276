//! Ensemble mode (beyond the paper): several independent packings (seeds)
//! on the same strain grid, pooled with seed-to-seed error bars.
//!
//! For every quantity q and state k, the ensemble reports the mean over
//! seeds q̄_k = (1/S) Σ_s q_{s,k} and its standard error
//! σ_k = √(Σ_s (q_{s,k} − q̄_k)² / (S (S − 1))), which, unlike multinomial
//! errors, includes the correlations of force chains within one packing.
//! The tanh fits across states are weighted by these errors.

use forcestat::tanh_fit::{TanhFit, fit_tanh};
use serde::{Deserialize, Serialize};

use crate::analysis::pipeline::{RunAnalysis, StateAnalysis};
use crate::error::{Error, Result};

/// Mean and standard error over seeds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanError {
    /// Mean over seeds.
    pub mean: f64,
    /// Standard error of the mean (NaN for one seed).
    pub error: f64,
}

impl MeanError {
    /// Mean and standard error of `values` (NaNs are skipped).
    ///
    /// ```
    /// let m = softshear::ensemble::MeanError::of(&[1.0, 2.0, 3.0]);
    /// assert_eq!(m.mean, 2.0);
    /// assert!((m.error - (1.0f64 / 3.0).sqrt()).abs() < 1e-15);
    /// ```
    pub fn of(values: &[f64]) -> MeanError {
        let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        let n = v.len() as f64;
        if v.is_empty() {
            return MeanError {
                mean: f64::NAN,
                error: f64::NAN,
            };
        }
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
        MeanError {
            mean,
            error: (var / n).sqrt(),
        }
    }
}

/// Pooled results of one strain state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnsembleState {
    /// Strain γ.
    pub gamma: f64,
    /// τ/p.
    pub stress_ratio: MeanError,
    /// Pressure.
    pub pressure: MeanError,
    /// Fabric anisotropy a.
    pub a: MeanError,
    /// Normal-force anisotropy a_n.
    pub a_n: MeanError,
    /// Tangential-force anisotropy a_t.
    pub a_t: MeanError,
    /// Joint-fit a_b.
    pub a_b: MeanError,
    /// Joint-fit ν, b, w, δ.
    pub joint: [MeanError; 4],
    /// ⟨|f_t|⟩/⟨f_n⟩.
    pub ft_over_fn: MeanError,
    /// P(f_n) per bin, mean and seed-to-seed error.
    pub p_fn: Vec<MeanError>,
    /// Bin centres of `p_fn`.
    pub f_centers: Vec<f64>,
}

/// An ensemble of runs on the same strain grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnsembleAnalysis {
    /// Number of seeds.
    pub seeds: usize,
    /// Per-state pooled results.
    pub states: Vec<EnsembleState>,
    /// τ/p = m tanh(γ/γ₀), weighted by the seed-to-seed errors.
    pub stress_ratio_fit: Option<TanhFit>,
    /// a_b = m tanh(nγ), weighted likewise.
    pub ab_fit: Option<TanhFit>,
}

fn pooled(runs: &[RunAnalysis], k: usize, f: impl Fn(&StateAnalysis) -> f64) -> MeanError {
    MeanError::of(&runs.iter().map(|r| f(&r.states[k])).collect::<Vec<_>>())
}

fn weighted_tanh(
    states: &[EnsembleState],
    q: impl Fn(&EnsembleState) -> MeanError,
) -> Option<TanhFit> {
    let g: Vec<f64> = states.iter().map(|s| s.gamma).collect();
    let y: Vec<f64> = states.iter().map(|s| q(s).mean).collect();
    let e: Vec<f64> = states.iter().map(|s| q(s).error).collect();
    if e.iter().all(|x| x.is_finite() && *x > 0.0) {
        fit_tanh(&g, &y, Some(&e)).ok()
    } else {
        fit_tanh(&g, &y, None).ok()
    }
}

/// Pools analyses of runs that share the strain grid (same Δγ and γ_max).
pub fn pool(runs: &[RunAnalysis]) -> Result<EnsembleAnalysis> {
    let Some(first) = runs.first() else {
        return Err(Error::Config {
            field: "seeds",
            value: "0".into(),
            reason: "an ensemble needs at least one run".into(),
        });
    };
    let n = first.states.len();
    for r in runs {
        let same = r.states.len() == n
            && r.states
                .iter()
                .zip(&first.states)
                .all(|(a, b)| (a.gamma - b.gamma).abs() < 1e-12)
            && r.options == first.options;
        if !same {
            return Err(Error::Config {
                field: "seeds",
                value: runs.len().to_string(),
                reason: "the runs of an ensemble must share the strain grid and analysis options"
                    .into(),
            });
        }
    }
    let states: Vec<EnsembleState> = (0..n)
        .map(|k| {
            let joint = |i: usize| {
                pooled(runs, k, |s| {
                    s.joint.as_ref().map_or(f64::NAN, |j| {
                        [j.params.nu, j.params.b, j.params.w, j.params.delta][i]
                    })
                })
            };
            let bins = first.states[k].p_fn.density.len();
            EnsembleState {
                gamma: first.states[k].gamma,
                stress_ratio: pooled(runs, k, |s| s.stress_ratio),
                pressure: pooled(runs, k, |s| s.pressure),
                a: pooled(runs, k, |s| s.tensor.a),
                a_n: pooled(runs, k, |s| s.tensor.a_n),
                a_t: pooled(runs, k, |s| s.tensor.a_t),
                a_b: pooled(runs, k, |s| {
                    s.joint.as_ref().map_or(f64::NAN, |j| j.params.a_b)
                }),
                joint: [joint(0), joint(1), joint(2), joint(3)],
                ft_over_fn: pooled(runs, k, |s| s.ft_over_fn),
                p_fn: (0..bins)
                    .map(|m| pooled(runs, k, |s| s.p_fn.density[m]))
                    .collect(),
                f_centers: first.states[k].p_fn.centers.clone(),
            }
        })
        .collect();
    Ok(EnsembleAnalysis {
        seeds: runs.len(),
        stress_ratio_fit: weighted_tanh(&states, |s| s.stress_ratio),
        ab_fit: weighted_tanh(&states, |s| s.a_b),
        states,
    })
}

/// Writes `ensemble.csv` (one line per state, mean and error of each
/// quantity) and `ensemble.json` into `dir`.
pub fn write_ensemble(e: &EnsembleAnalysis, dir: &std::path::Path) -> Result<()> {
    let mut t = String::from(
        "gamma,stress_ratio,stress_ratio_err,pressure,pressure_err,a,a_err,a_n,a_n_err,a_t,a_t_err,a_b,a_b_err,delta,delta_err,ft_over_fn,ft_over_fn_err\n",
    );
    for s in &e.states {
        let v = [
            s.stress_ratio,
            s.pressure,
            s.a,
            s.a_n,
            s.a_t,
            s.a_b,
            s.joint[3],
            s.ft_over_fn,
        ];
        let mut parts = vec![format!("{:e}", s.gamma)];
        for m in v {
            parts.push(format!("{:e}", m.mean));
            parts.push(format!("{:e}", m.error));
        }
        t.push_str(&parts.join(","));
        t.push('\n');
    }
    crate::store::write_atomic(&dir.join("ensemble.csv"), t.as_bytes())?;
    let json = serde_json::to_string_pretty(e).expect("ensemble serialises");
    crate::store::write_atomic(&dir.join("ensemble.json"), json.as_bytes())
}
