//! Sweep specs: a base configuration, axes of values and seeds, expanded
//! into the stable list of tasks.

use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::error::{Error, Result};
use crate::simulation::config::RunConfig;
use crate::simulation::field_path::{ConfigFields, FieldEdit};

/// How the axes of a sweep combine into points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Combine {
    /// Every combination (the Cartesian product), first axis slowest.
    #[default]
    Grid,
    /// The k-th values of every axis together (all axes equally long).
    Zip,
}

/// One swept configuration field. A group of fields can be swept whole,
/// e.g. `field = "relaxer"` with `values = [{ Fire = {} }, { Damped = {} }]`
/// (missing fields of a value take their defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepAxis {
    /// Dotted path of a [`RunConfig`] field, as in its JSON:
    /// `contact.mu`, `contact.kt_ratio`, `compression.target_overlap`,
    /// `shear.dgamma`, `shear.protocol` (`"pure-shear"`, `"simple-shear"`),
    /// `relaxer.Fire.tolerance`, `packing.n`, ….
    pub field: String,
    /// The values it takes (of the field's type).
    pub values: Vec<Value>,
}

/// A sweep: the runs of a base configuration at every point of some axes,
/// each for every seed.
///
/// In TOML (`softshear sweep plan SPEC.toml`):
///
/// ```toml
/// mode = "grid"            # or "zip"; default grid
/// seeds = [1, 2, 3]        # the packing seeds of every point; default [1]
///
/// [base]                   # any RunConfig fields; missing ones take defaults
/// packing.n = 2000
/// shear.gamma_max = 0.01
///
/// [[axes]]
/// field = "contact.mu"
/// values = [0.1, 0.3, 0.5]
///
/// [[axes]]
/// field = "contact.kt_ratio"
/// values = [0.25, 0.5]
/// ```
///
/// Task order (stable, the index of a task in `sweep.json`): points in the
/// order of nested loops over the axes as written (the first axis outermost;
/// with `zip`, the k-th point takes the k-th value of every axis), seeds
/// innermost: task = point · (number of seeds) + (position of the seed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// The configuration every task starts from (partial: missing fields
    /// take their defaults).
    #[serde(default)]
    pub base: serde_json::Map<String, Value>,
    /// How the axes combine.
    #[serde(default)]
    pub mode: Combine,
    /// Seeds of the random packing, for every point.
    #[serde(default = "default_seeds")]
    pub seeds: Vec<u64>,
    /// The swept fields.
    #[serde(default)]
    pub axes: Vec<SweepAxis>,
}

fn default_seeds() -> Vec<u64> {
    vec![1]
}

impl Default for SweepSpec {
    /// The base configuration once, seed 1.
    fn default() -> Self {
        SweepSpec {
            base: serde_json::Map::new(),
            mode: Combine::Grid,
            seeds: default_seeds(),
            axes: Vec::new(),
        }
    }
}

/// One run of a sweep, before it is placed in a directory.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepPoint {
    /// Index of the point (the combination of axis values).
    pub point: usize,
    /// The seed.
    pub seed: u64,
    /// The value of every axis, in the spec's order.
    pub values: Vec<Value>,
    /// The full configuration.
    pub config: RunConfig,
}

impl SweepSpec {
    /// Reads a spec from TOML (`.toml`) or JSON (any other extension).
    pub fn load(path: impl AsRef<Path>) -> Result<SweepSpec> {
        crate::simulation::config::read_toml_or_json(path.as_ref())
    }

    /// Every run of the sweep, in task order; `path` names the spec in
    /// errors.
    ///
    /// ```
    /// use softshear::sweep::SweepSpec;
    /// let spec: SweepSpec = toml::from_str(
    ///     "seeds = [1, 2]\n[base]\npacking.n = 300\n[[axes]]\nfield = \"contact.mu\"\nvalues = [0.1, 0.5]\n",
    /// ).unwrap();
    /// let runs = spec.expand("spec.toml".as_ref()).unwrap();
    /// let mu_seed: Vec<_> = runs.iter().map(|r| (r.config.contact.mu, r.seed)).collect();
    /// assert_eq!(mu_seed, [(0.1, 1), (0.1, 2), (0.5, 1), (0.5, 2)]);
    /// assert!(runs.iter().all(|r| r.config.packing.n == 300));
    /// ```
    pub fn expand(&self, path: &Path) -> Result<Vec<SweepPoint>> {
        let err = |field: String, message: String| Error::SweepSpec {
            path: path.to_path_buf(),
            field,
            message,
        };
        let base: RunConfig = serde_json::from_value(Value::Object(self.base.clone()))
            .map_err(|e| err("base".into(), e.to_string()))?;
        base.validate()
            .map_err(|e| err("base".into(), e.to_string()))?;
        let fields = ConfigFields::of(&base);
        if self.seeds.is_empty() {
            return Err(err("seeds".into(), "no seeds: give at least one".into()));
        }
        let mut seen = std::collections::BTreeSet::new();
        if let Some(s) = self.seeds.iter().find(|s| !seen.insert(**s)) {
            return Err(err("seeds".into(), format!("seed {s} is listed twice")));
        }
        for (i, axis) in self.axes.iter().enumerate() {
            let at = format!("axes[{i}]");
            if axis.values.is_empty() {
                return Err(err(
                    format!("{at}.values"),
                    format!("`{}` has no values", axis.field),
                ));
            }
            if axis.field == "packing.seed" {
                return Err(err(
                    format!("{at}.field"),
                    "seeds are swept by the spec's `seeds` list".into(),
                ));
            }
            if self.axes[..i].iter().any(|a| a.field == axis.field) {
                return Err(err(
                    format!("{at}.field"),
                    format!("`{}` is swept twice", axis.field),
                ));
            }
            fields
                .check_path(&axis.field)
                .map_err(|message| err(format!("{at}.field"), message))?;
            // On a grid a repeated value repeats whole points; zipped, a
            // value may repeat while the other axes differ (checked below).
            axis.check_values(&fields, self.mode == Combine::Grid)
                .map_err(|(k, message)| err(format!("{at}.values[{k}]"), message))?;
        }
        let combos = self.combinations().map_err(|m| err("axes".into(), m))?;
        if self.mode == Combine::Zip {
            self.check_distinct_points(combos.len())
                .map_err(|m| err("axes".into(), m))?;
        }
        let mut out = Vec::with_capacity(combos.len() * self.seeds.len());
        for (point, picks) in combos.iter().enumerate() {
            let edits: Vec<FieldEdit> = picks
                .iter()
                .enumerate()
                .map(|(i, &k)| FieldEdit {
                    path: self.axes[i].field.clone(),
                    value: self.axes[i].values[k].clone(),
                })
                .collect();
            let located = |message: String| {
                let at = picks
                    .iter()
                    .enumerate()
                    .map(|(i, &k)| format!("axes[{i}].values[{k}]"))
                    .collect::<Vec<_>>()
                    .join(", ");
                err(if at.is_empty() { "base".into() } else { at }, message)
            };
            let config = fields.apply(&edits).map_err(|e| located(e.to_string()))?;
            let values = picks
                .iter()
                .enumerate()
                .map(|(i, &k)| self.axes[i].values[k].clone())
                .collect::<Vec<_>>();
            for &seed in &self.seeds {
                let mut config = config;
                config.packing.seed = seed;
                out.push(SweepPoint {
                    point,
                    seed,
                    values: values.clone(),
                    config,
                });
            }
        }
        Ok(out)
    }

    /// Zipped axes: no two points with the same value on every axis.
    fn check_distinct_points(&self, points: usize) -> std::result::Result<(), String> {
        for k in 0..points {
            for j in 0..k {
                if self
                    .axes
                    .iter()
                    .all(|a| same_value(&a.values[j], &a.values[k]))
                {
                    return Err(format!(
                        "points {j} and {k} are the same (every axis has the same value at \
                         index {j} and {k})"
                    ));
                }
            }
        }
        Ok(())
    }

    /// For every point, the index into each axis's values.
    fn combinations(&self) -> std::result::Result<Vec<Vec<usize>>, String> {
        let lens: Vec<usize> = self.axes.iter().map(|a| a.values.len()).collect();
        match self.mode {
            Combine::Zip => {
                let n = lens.first().copied().unwrap_or(1);
                if lens.iter().any(|&l| l != n) {
                    return Err(format!(
                        "zipped axes need equally many values, got {lens:?}"
                    ));
                }
                Ok((0..n).map(|k| vec![k; lens.len()]).collect())
            }
            Combine::Grid => {
                let mut out = vec![Vec::new()];
                for &l in &lens {
                    out = out
                        .into_iter()
                        .flat_map(|prefix: Vec<usize>| {
                            (0..l).map(move |k| {
                                let mut p = prefix.clone();
                                p.push(k);
                                p
                            })
                        })
                        .collect();
                }
                Ok(out)
            }
        }
    }
}

/// Whether two axis values are the same (numbers by value: `1` and `1.0`).
fn same_value(a: &Value, b: &Value) -> bool {
    a == b || matches!((a.as_f64(), b.as_f64()), (Some(x), Some(y)) if x == y)
}

impl SweepAxis {
    /// Checks the axis's values against the spelled-out base `base`:
    /// with `no_repeats`, no value twice (two identical points of a grid),
    /// and a null only where the field may be unset (TOML's `nan` arrives
    /// as null: NaN cannot be swept). Returns the index of the bad value
    /// and why.
    fn check_values(
        &self,
        fields: &ConfigFields,
        no_repeats: bool,
    ) -> std::result::Result<(), (usize, String)> {
        for (k, v) in self.values.iter().enumerate() {
            let repeat = self.values[..k].iter().position(|u| same_value(u, v));
            if let Some(j) = repeat.filter(|_| no_repeats) {
                return Err((
                    k,
                    format!("`{}` = {v} is listed twice (values[{j}] too)", self.field),
                ));
            }
            if v.is_null() && !fields.admits_null(&self.field).map_err(|m| (k, m))? {
                return Err((
                    k,
                    format!(
                        "`{}` needs a number, not null (a NaN, which TOML allows, reads as \
                         null: NaN cannot be swept)",
                        self.field
                    ),
                ));
            }
        }
        Ok(())
    }
}
