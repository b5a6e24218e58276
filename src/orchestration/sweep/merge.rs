//! Pooling the finished tasks of a sweep: one row per run, one row per
//! point with seed-to-seed errors, a summary and one figure per axis.
//!
//! The error of a point is the seed-to-seed standard error of the runs' own
//! fits, σ = √(Σ_s (q_s − q̄)² / (S (S − 1))) over its S finished seeds, not
//! the error of a fit to pooled curves (which ignores how much packings
//! differ and understates the scatter).

use std::path::{Path, PathBuf};

use super::numbers::RunNumbers;
use super::plan::SweepPlan;
use super::summary::{MergeSummary, PointSummary, PooledNumber, value_text};
use super::task::{TaskDir, TaskResult, TaskStatus};
use crate::analysis::ensemble::MeanError;
use crate::error::{Error, Result};
use crate::store::write_atomic;

/// The files a merge wrote, and what it pooled.
#[derive(Debug, Clone, PartialEq)]
pub struct MergeReport {
    /// The summary (also in `merged/summary.json`).
    pub summary: MergeSummary,
    /// Every file written.
    pub files: Vec<PathBuf>,
}

/// A cell of a CSV row: quoted if it holds a comma, quote or newline.
fn csv_cell(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn number_text(v: f64) -> String {
    // `{:e}` is the shortest text that reads back to the same bits.
    if v.is_nan() {
        "NaN".into()
    } else {
        format!("{v:e}")
    }
}

fn runs_csv(plan: &SweepPlan, results: &[TaskResult]) -> String {
    let mut header = vec!["task".to_string(), "point".into()];
    header.extend(plan.axis_fields().iter().map(|f| csv_cell(f)));
    header.push("seed".into());
    header.extend(RunNumbers::COLUMNS.iter().map(|c| c.to_string()));
    header.extend(["states".into(), "wall_time_s".into()]);
    let mut s = header.join(",") + "\n";
    for r in results {
        let mut row = vec![r.index.to_string(), r.point.to_string()];
        row.extend(r.values.iter().map(|v| csv_cell(&value_text(v))));
        row.push(r.seed.to_string());
        let values = r.numbers.values();
        row.extend(values[..values.len() - 1].iter().map(|&v| number_text(v)));
        row.push(r.numbers.iterations.to_string());
        row.push(r.states.to_string());
        row.push(format!("{:.3}", r.wall_time_s));
        s.push_str(&row.join(","));
        s.push('\n');
    }
    s
}

fn points_csv(plan: &SweepPlan, points: &[PointSummary]) -> String {
    let mut header = vec!["point".to_string()];
    header.extend(plan.axis_fields().iter().map(|f| csv_cell(f)));
    header.extend(["seeds_planned".into(), "seeds_done".into()]);
    for c in RunNumbers::COLUMNS {
        header.push(c.into());
        header.push(format!("{c}_err"));
    }
    let mut s = header.join(",") + "\n";
    for p in points {
        let mut row = vec![p.point.to_string()];
        row.extend(p.values.iter().map(|v| csv_cell(&value_text(v))));
        row.push(p.seeds_planned.to_string());
        row.push(p.seeds_done.to_string());
        for n in &p.numbers {
            row.push(number_text(n.mean.unwrap_or(f64::NAN)));
            row.push(number_text(n.error.unwrap_or(f64::NAN)));
        }
        s.push_str(&row.join(","));
        s.push('\n');
    }
    s
}

/// The numbers of `points.md`, as (column of [`RunNumbers::COLUMNS`], header).
const MARKDOWN_COLUMNS: [(&str, &str); 13] = [
    ("m", "m (τ/p)"),
    ("gamma0", "γ₀"),
    ("gamma0_g015", "γ₀ (γ ≤ 0.015)"),
    ("gamma0_g020", "γ₀ (γ ≤ 0.02)"),
    ("ab_m", "m (a_b)"),
    ("ab_n", "n (a_b)"),
    ("ab_n_g015", "n (γ ≤ 0.015)"),
    ("at_over_an", "a_t/a_n"),
    ("delta", "δ"),
    ("axis_rotation_deg", "rotation (°)"),
    ("jammed_to_gamma", "jammed to γ"),
    ("paper_distance", "distance"),
    ("iterations", "iterations"),
];

/// "mean ± error" with three significant digits (`–` without a value).
fn mean_error_text(n: &PooledNumber) -> String {
    mean_error(n.mean, n.error)
}

/// "mean ± error" with three significant digits; the mean alone without an
/// error, `–` without a mean (also the calibration's tables).
pub(crate) fn mean_error(mean: Option<f64>, error: Option<f64>) -> String {
    let fmt = |v: f64| {
        if v == 0.0 {
            "0".into()
        } else if (1e-2..1e4).contains(&v.abs()) {
            let digits = (2 - v.abs().log10().floor() as i32).clamp(0, 6) as usize;
            format!("{v:.digits$}")
        } else {
            format!("{v:.2e}")
        }
    };
    match (mean, error) {
        (Some(m), Some(e)) => format!("{} ± {}", fmt(m), fmt(e)),
        (Some(m), None) => fmt(m),
        _ => "–".into(),
    }
}

fn points_markdown(plan: &SweepPlan, points: &[PointSummary]) -> String {
    let mut header = vec!["point".to_string()];
    header.extend(plan.axis_fields().iter().map(|f| format!("`{f}`")));
    header.push("seeds".into());
    header.extend(MARKDOWN_COLUMNS.iter().map(|(_, h)| h.to_string()));
    let mut s = format!("| {} |\n", header.join(" | "));
    s.push_str(&format!("|{}\n", "---|".repeat(header.len())));
    for p in points {
        let mut row = vec![p.point.to_string()];
        row.extend(p.values.iter().map(value_text));
        row.push(format!("{}/{}", p.seeds_done, p.seeds_planned));
        for (name, _) in MARKDOWN_COLUMNS {
            let n = p.numbers.iter().find(|n| n.name == name);
            row.push(n.map_or("–".into(), mean_error_text));
        }
        s.push_str(&format!("| {} |\n", row.join(" | ")));
    }
    s
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// Pools every finished task of the sweep in `dir` into `dir/merged/`:
/// `runs.csv` (one row per finished run: task, point, the swept values,
/// seed, [`RunNumbers`], states, wall time), `points.csv` (per point: means
/// and seed-to-seed standard errors; `points.md` the same as a Markdown
/// table of the headline numbers, mean ± error), `summary.json` ([`MergeSummary`],
/// listing what is missing) and `figures/sweep_<field>.{svg,png}` (each
/// number against each swept field, seed error bars). A partly finished
/// sweep merges what has finished. Everything but the wall-time column is
/// a pure function of the tasks' configurations.
pub fn merge_sweep(dir: impl AsRef<Path>) -> Result<MergeReport> {
    let dir = dir.as_ref();
    let plan = SweepPlan::load(dir)?;
    let mut results = Vec::new();
    let (mut missing, mut failed) = (Vec::new(), Vec::new());
    for t in &plan.tasks {
        match TaskDir::new(dir, t).status()? {
            TaskStatus::Done(r) => {
                if r.index != t.index || r.seed != t.seed || r.values != t.values {
                    return Err(Error::Sweep {
                        dir: dir.to_path_buf(),
                        message: format!(
                            "{}: result.json belongs to another task (task {}, seed {}, \
                             values {}; this task is {}, seed {}, values {})",
                            t.dir.display(),
                            r.index,
                            r.seed,
                            serde_json::Value::from(r.values.clone()),
                            t.index,
                            t.seed,
                            serde_json::Value::from(t.values.clone())
                        ),
                    });
                }
                results.push(*r);
            }
            TaskStatus::Failed(_) => {
                missing.push(t.index);
                failed.push(t.index);
            }
            _ => missing.push(t.index),
        }
    }
    let mut points = Vec::with_capacity(plan.points());
    for point in 0..plan.points() {
        let planned: Vec<_> = plan.tasks.iter().filter(|t| t.point == point).collect();
        let done: Vec<&TaskResult> = results.iter().filter(|r| r.point == point).collect();
        let numbers = RunNumbers::COLUMNS
            .iter()
            .enumerate()
            .map(|(k, name)| {
                let v: Vec<f64> = done.iter().map(|r| r.numbers.values()[k]).collect();
                let me = MeanError::of(&v);
                PooledNumber {
                    name: name.to_string(),
                    mean: finite(me.mean),
                    error: finite(me.error),
                }
            })
            .collect();
        points.push(PointSummary {
            point,
            values: planned[0].values.clone(),
            seeds_planned: planned.len(),
            seeds_done: done.len(),
            numbers,
        });
    }
    let summary = MergeSummary {
        tasks: plan.tasks.len(),
        done: results.len(),
        missing,
        failed,
        axes: plan.axis_fields().iter().map(|s| s.to_string()).collect(),
        points,
    };
    let out = dir.join("merged");
    let mut files = Vec::new();
    let mut write = |name: &str, bytes: &[u8]| -> Result<()> {
        let p = out.join(name);
        write_atomic(&p, bytes)?;
        files.push(p);
        Ok(())
    };
    write("runs.csv", runs_csv(&plan, &results).as_bytes())?;
    write("points.csv", points_csv(&plan, &summary.points).as_bytes())?;
    write(
        "points.md",
        points_markdown(&plan, &summary.points).as_bytes(),
    )?;
    let json = serde_json::to_string_pretty(&summary).expect("summary serialises");
    write("summary.json", json.as_bytes())?;
    #[cfg(feature = "figures")]
    {
        let figures: Vec<_> = (0..plan.spec.axes.len())
            .map(|k| super::figures::sweep_axis(&plan, &summary.points, k))
            .collect();
        for f in crate::presentation::figures::write_figures(&figures, &out.join("figures"))? {
            files.push(f.svg);
            files.push(f.png);
        }
    }
    Ok(MergeReport { summary, files })
}
