//! What a merged sweep pools: per point the mean and seed-to-seed error of
//! every number ([`PointSummary`], [`PooledNumber`]), the whole
//! `summary.json` ([`MergeSummary`]), and the text of an axis value.

use serde::{Deserialize, Serialize};
use serde_json::Value;

#[cfg(doc)]
use super::numbers::RunNumbers;

/// Pooled numbers of one point of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointSummary {
    /// Index of the point.
    pub point: usize,
    /// Its axis values, in the spec's order.
    pub values: Vec<Value>,
    /// Seeds planned.
    pub seeds_planned: usize,
    /// Seeds finished.
    pub seeds_done: usize,
    /// Mean and seed-to-seed standard error of every number, in the order of
    /// [`RunNumbers::COLUMNS`] (NaN as `null`: no finished seed, or one).
    pub numbers: Vec<PooledNumber>,
}

/// Mean and seed-to-seed standard error of one number at one point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PooledNumber {
    /// Which number ([`RunNumbers::COLUMNS`]).
    pub name: String,
    /// Mean over the finished seeds (`null`: none).
    pub mean: Option<f64>,
    /// Standard error of the mean (`null`: fewer than two seeds).
    pub error: Option<f64>,
}

/// What `summary.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MergeSummary {
    /// Tasks planned.
    pub tasks: usize,
    /// Tasks finished and pooled.
    pub done: usize,
    /// Tasks not finished (not started, interrupted, running or failed).
    pub missing: Vec<usize>,
    /// Of those, the ones whose last attempt failed.
    pub failed: Vec<usize>,
    /// The swept fields.
    pub axes: Vec<String>,
    /// Every point.
    pub points: Vec<PointSummary>,
}

/// An axis value as CSV text: strings bare, anything else as JSON.
pub fn value_text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}
