//! Calibration specs: a base configuration, the knobs to search, the
//! seeds of every evaluation, the target and the budget.

use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::analysis::paper::PAPER;
use crate::error::{Error, Result};
use crate::orchestration::sweep::{RunNumbers, SweepSpec};

/// How a continuous knob's range is searched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scale {
    /// Uniformly in the value.
    #[default]
    Linear,
    /// Uniformly in its logarithm (a positive range spanning decades).
    Log,
}

/// One configuration field the calibration varies: a continuous range or a
/// set of choices (exactly one of the two).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Knob {
    /// Dotted path of a [`crate::RunConfig`] field, as for sweep axes
    /// (`compression.mu`, `compression.target_overlap`, …).
    pub field: String,
    /// `[lo, hi]` of a continuous knob (lo < hi).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range: Option<[f64; 2]>,
    /// How the range is searched.
    #[serde(default)]
    pub scale: Scale,
    /// The values of a discrete knob (of the field's type, at least two).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub choices: Option<Vec<Value>>,
}

impl Knob {
    /// The knob's value at the unit coordinate `u ∈ [0, 1]`: the range
    /// mapped linearly or logarithmically, or the choice `⌊u·k⌋` of `k`.
    ///
    /// ```
    /// use softshear::calibrate::{Knob, Scale};
    /// let k = Knob { field: "compression.target_overlap".into(), range: Some([0.001, 0.1]),
    ///     scale: Scale::Log, choices: None };
    /// assert!((k.value(0.5).as_f64().unwrap() - 0.01).abs() < 1e-15);
    /// ```
    pub fn value(&self, u: f64) -> Value {
        let u = u.clamp(0.0, 1.0);
        match (&self.range, &self.choices) {
            (_, Some(c)) => c[((u * c.len() as f64) as usize).min(c.len() - 1)].clone(),
            (Some([lo, hi]), None) => {
                let v = match self.scale {
                    Scale::Linear => lo + u * (hi - lo),
                    Scale::Log => (lo.ln() + u * (hi.ln() - lo.ln())).exp(),
                };
                Value::from(v)
            }
            (None, None) => Value::Null,
        }
    }

    /// The unit coordinate where a search for this knob samples: discrete
    /// knobs at the centre of their choice's interval, continuous ones as
    /// they are.
    pub fn snap(&self, u: f64) -> f64 {
        match &self.choices {
            Some(c) => {
                let k = c.len() as f64;
                (((u.clamp(0.0, 1.0) * k) as usize).min(c.len() - 1) as f64 + 0.5) / k
            }
            None => u.clamp(0.0, 1.0),
        }
    }
}

/// One target number: a summary quantity of a run ([`RunNumbers::COLUMNS`]),
/// its value and the deviation that counts as one unit of distance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetQuantity {
    /// A column of [`RunNumbers::COLUMNS`] (`m`, `gamma0`, `ab_m`, …).
    pub quantity: String,
    /// The value to reach.
    pub value: f64,
    /// The deviation worth one unit of distance (> 0).
    pub tolerance: f64,
    /// Its weight in the distance (≥ 0, default 1).
    #[serde(default = "one")]
    pub weight: f64,
}

fn one() -> f64 {
    1.0
}

/// A calibration: the sequence of seed ensembles that brings a run's
/// summary quantities closest to a target.
///
/// In TOML (`softshear calibrate SPEC.toml --out DIR`):
///
/// ```toml
/// seeds = [1, 2]          # the packings of every evaluation
/// budget = 24             # evaluations in all, the initial design included
/// batch = 2               # points per round (run in parallel, e.g. on Slurm)
/// initial = 8             # the space-filling design before the surrogate
/// design_seed = 1         # seed of the design and the acquisition
///
/// [base]                  # any RunConfig fields; missing ones take defaults
/// packing.n = 10000
/// shear.spring_loading = "relaxation-only"
///
/// [[knobs]]
/// field = "compression.mu"
/// range = [0.0, 0.5]
///
/// [[knobs]]
/// field = "compression.target_overlap"
/// range = [0.003, 0.012]
/// scale = "log"
///
/// # No [[target]]: the paper's table (softshear::paper), each number's
/// # tolerance its own value, so that the distance is paper::distance.
/// [[target]]
/// quantity = "gamma0"
/// value = 0.005
/// tolerance = 0.00125
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationSpec {
    /// The configuration every evaluation starts from (partial).
    #[serde(default)]
    pub base: serde_json::Map<String, Value>,
    /// Seeds of every evaluation's ensemble.
    #[serde(default = "default_seeds")]
    pub seeds: Vec<u64>,
    /// The knobs searched.
    pub knobs: Vec<Knob>,
    /// The target; empty: the paper's table.
    #[serde(default)]
    pub target: Vec<TargetQuantity>,
    /// Evaluations in all.
    pub budget: usize,
    /// Points per round.
    #[serde(default = "default_batch")]
    pub batch: usize,
    /// Size of the initial space-filling design (default: 2 per knob + 2,
    /// at least one batch, at most the budget).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<usize>,
    /// Seed of the design and of the acquisition's candidates.
    #[serde(default = "one_u64")]
    pub design_seed: u64,
}

fn default_seeds() -> Vec<u64> {
    vec![1, 2]
}

fn default_batch() -> usize {
    1
}

fn one_u64() -> u64 {
    1
}

impl CalibrationSpec {
    /// Reads a spec from TOML (`.toml`) or JSON and checks it
    /// ([`CalibrationSpec::check`]).
    pub fn load(path: impl AsRef<Path>) -> Result<CalibrationSpec> {
        let spec: CalibrationSpec = crate::simulation::config::read_toml_or_json(path.as_ref())?;
        spec.check(path.as_ref())?;
        Ok(spec)
    }

    /// The size of the initial design.
    pub fn initial_design(&self) -> usize {
        self.initial
            .unwrap_or(2 * self.knobs.len() + 2)
            .max(self.batch)
            .min(self.budget)
    }

    /// The target quantities: the spec's, or the paper's table with each
    /// number's tolerance its own value.
    pub fn targets(&self) -> Vec<TargetQuantity> {
        if !self.target.is_empty() {
            return self.target.clone();
        }
        let names = ["m", "gamma0", "ab_m", "ab_n", "at_over_an", "delta"];
        names
            .iter()
            .zip(PAPER.values())
            .map(|(n, v)| TargetQuantity {
                quantity: (*n).into(),
                value: v,
                tolerance: v.abs(),
                weight: 1.0,
            })
            .collect()
    }

    /// The sweep of one round: the base with the knobs as zipped axes at
    /// the unit points `points`, every point for every seed.
    pub fn round_sweep(&self, points: &[Vec<f64>]) -> SweepSpec {
        SweepSpec {
            base: self.base.clone(),
            mode: crate::orchestration::sweep::Combine::Zip,
            seeds: self.seeds.clone(),
            axes: self
                .knobs
                .iter()
                .enumerate()
                .map(|(k, knob)| crate::orchestration::sweep::SweepAxis {
                    field: knob.field.clone(),
                    values: points.iter().map(|p| knob.value(p[k])).collect(),
                })
                .collect(),
        }
    }

    /// Every check a spec must pass before anything runs, each error naming
    /// the spec's field: knobs with a range or choices (not both), ranges
    /// that are not empty (log ranges positive), fields that exist and take
    /// the knobs' values (the base with each knob at both ends validated as
    /// a configuration), target quantities that exist with positive
    /// tolerances, a budget and batch that make sense.
    pub fn check(&self, path: &Path) -> Result<()> {
        let err = |field: String, message: String| Error::CalibrationSpec {
            path: path.to_path_buf(),
            field,
            message,
        };
        if self.knobs.is_empty() {
            return Err(err("knobs".into(), "no knobs: give at least one".into()));
        }
        for (i, k) in self.knobs.iter().enumerate() {
            let at = format!("knobs[{i}]");
            match (&k.range, &k.choices) {
                (Some(_), Some(_)) => {
                    return Err(err(at, "give a range or choices, not both".into()));
                }
                (None, None) => return Err(err(at, "give a range or choices".into())),
                (Some([lo, hi]), None) => {
                    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                        return Err(err(
                            format!("{at}.range"),
                            format!("[{lo}, {hi}] is empty: the range needs lo < hi, both finite"),
                        ));
                    }
                    if k.scale == Scale::Log && *lo <= 0.0 {
                        return Err(err(
                            format!("{at}.range"),
                            format!("a log scale needs a positive range, not [{lo}, {hi}]"),
                        ));
                    }
                }
                (None, Some(c)) => {
                    if c.len() < 2 {
                        return Err(err(
                            format!("{at}.choices"),
                            "a discrete knob needs at least two choices".into(),
                        ));
                    }
                }
            }
            if self.knobs[..i].iter().any(|o| o.field == k.field) {
                return Err(err(
                    format!("{at}.field"),
                    format!("`{}` is a knob twice", k.field),
                ));
            }
            if k.field == "packing.seed" {
                return Err(err(
                    format!("{at}.field"),
                    "seeds are the spec's `seeds` list, not a knob".into(),
                ));
            }
        }
        // The knobs' fields and values, through the sweep's own checks: the
        // round of the two corners of the unit cube.
        let corners = vec![vec![0.0; self.knobs.len()], vec![1.0; self.knobs.len()]];
        self.round_sweep(&corners)
            .expand(path)
            .map_err(|e| match e {
                Error::SweepSpec { field, message, .. } => {
                    err(field.replacen("axes", "knobs", 1), message)
                }
                other => other,
            })?;
        for (i, t) in self.target.iter().enumerate() {
            let at = format!("target[{i}]");
            if !RunNumbers::COLUMNS.contains(&t.quantity.as_str()) {
                return Err(err(
                    format!("{at}.quantity"),
                    format!(
                        "unknown quantity `{}`: a run's summary has {}",
                        t.quantity,
                        RunNumbers::COLUMNS.join(", ")
                    ),
                ));
            }
            if !(t.tolerance > 0.0 && t.tolerance.is_finite()) {
                return Err(err(
                    format!("{at}.tolerance"),
                    format!("{} is not a positive number", t.tolerance),
                ));
            }
            if !(t.weight >= 0.0 && t.weight.is_finite() && t.value.is_finite()) {
                return Err(err(
                    at,
                    "value must be finite and weight a non-negative number".into(),
                ));
            }
        }
        if !self.target.is_empty() && self.target.iter().all(|t| t.weight == 0.0) {
            return Err(err("target".into(), "every weight is zero".into()));
        }
        if self.budget == 0 {
            return Err(err("budget".into(), "a budget of 0 evaluations".into()));
        }
        if self.batch == 0 || self.batch > self.budget {
            return Err(err(
                "batch".into(),
                format!(
                    "{} points per round with a budget of {}",
                    self.batch, self.budget
                ),
            ));
        }
        if self.initial == Some(0) {
            return Err(err(
                "initial".into(),
                "an initial design of 0 points".into(),
            ));
        }
        if self.seeds.is_empty() {
            return Err(err("seeds".into(), "no seeds: give at least one".into()));
        }
        Ok(())
    }
}
