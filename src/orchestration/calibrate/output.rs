//! What a calibration writes: `calibration.csv` after every round; at the
//! end the best point (`best.json`, and `best.toml` a ready configuration)
//! and, with the `figures` feature, its figures.

use std::fmt::Write as _;
use std::path::Path;

use serde_json::{Map, Value};

use super::evaluation::{Evaluation, PACKING_COLUMNS, best};
use super::spec::CalibrationSpec;
use crate::error::{Error, Result};
use crate::orchestration::sweep::merge::mean_error;
use crate::orchestration::sweep::{RunNumbers, value_text};
use crate::store::{csv_bytes, write_atomic};

/// `DIR/calibration.csv`: one row per evaluation (index, the knobs'
/// values, distance ± error, seeds, task time, every quantity ± error,
/// then the packing's characteristics ± error).
pub fn write_table(spec: &CalibrationSpec, dir: &Path, evals: &[Evaluation]) -> Result<()> {
    let mut header: Vec<String> = vec!["evaluation".into()];
    header.extend(spec.knobs.iter().map(|k| k.field.clone()));
    header.extend(
        ["distance", "distance_err", "seeds", "task_time_s"]
            .iter()
            .map(|s| s.to_string()),
    );
    for c in RunNumbers::COLUMNS.iter().chain(&PACKING_COLUMNS) {
        header.push(c.to_string());
        header.push(format!("{c}_err"));
    }
    let rows: Vec<Vec<String>> = evals
        .iter()
        .map(|e| {
            let mut row: Vec<String> = vec![e.index.to_string()];
            row.extend(e.values.iter().map(value_text));
            row.extend([
                format!("{:?}", e.distance),
                format!("{:?}", e.distance_err),
                e.seeds.to_string(),
                format!("{:.1}", e.task_time_s),
            ]);
            for q in e.quantities.iter().chain(&e.packing) {
                row.push(format!("{:?}", q.mean));
                row.push(format!("{:?}", q.error));
            }
            row
        })
        .collect();
    let path = dir.join("calibration.csv");
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    let bytes = csv_bytes(&path, Some(&header), &rows)?;
    write_atomic(&path, &bytes)
}

/// The best point's configuration (the first seed's packing).
pub fn best_config(
    spec: &CalibrationSpec,
    b: &Evaluation,
) -> Result<crate::simulation::config::RunConfig> {
    let sweep = spec.round_sweep(std::slice::from_ref(&b.x));
    let point = sweep
        .expand(Path::new("calibration.json"))?
        .into_iter()
        .next()
        .expect("a sweep of one point has a task");
    Ok(point.config)
}

/// Writes the table, `best.json`, `best.toml`, `calibration.md` and the
/// figures.
pub fn write_results(spec: &CalibrationSpec, dir: &Path, evals: &[Evaluation]) -> Result<()> {
    write_table(spec, dir, evals)?;
    let Some(b) = best(evals) else {
        return Err(Error::Calibration {
            dir: dir.to_path_buf(),
            message: "no evaluation has a distance: every one lacks a target quantity".into(),
        });
    };
    let config = best_config(spec, b)?;
    let mut knobs = Map::new();
    for (k, v) in spec.knobs.iter().zip(&b.values) {
        knobs.insert(k.field.clone(), v.clone());
    }
    let mut quantities = Map::new();
    for (c, q) in RunNumbers::COLUMNS.iter().zip(&b.quantities) {
        quantities.insert(
            (*c).into(),
            serde_json::json!({ "mean": finite(q.mean), "error": finite(q.error) }),
        );
    }
    let json = serde_json::json!({
        "evaluation": b.index,
        "knobs": knobs,
        "distance": finite(b.distance),
        "distance_err": finite(b.distance_err),
        "seeds": b.seeds,
        "quantities": quantities,
        "evaluations": evals.len(),
        "task_time_s": evals.iter().map(|e| e.task_time_s).sum::<f64>(),
    });
    write_atomic(
        &dir.join("best.json"),
        serde_json::to_string_pretty(&json)
            .expect("json serialises")
            .as_bytes(),
    )?;
    let toml = toml::to_string(&config).map_err(|e| Error::Calibration {
        dir: dir.to_path_buf(),
        message: format!("the best configuration cannot be written as TOML: {e}"),
    })?;
    let header = format!(
        "# The best point of the calibration in this directory (evaluation {}, distance \
         {:.4} ± {:.4}): softshear run --config best.toml --out RUN\n",
        b.index, b.distance, b.distance_err
    );
    write_atomic(&dir.join("best.toml"), format!("{header}{toml}").as_bytes())?;
    write_summary(spec, dir, evals, b)?;
    #[cfg(feature = "figures")]
    {
        let s = super::evaluation::surrogate(evals);
        let figs = super::figures::calibration_figures(spec, evals, s.as_ref(), Some(b));
        crate::presentation::figures::write_figures(&figs, &dir.join("figures"))?;
    }
    Ok(())
}

fn finite(v: f64) -> Value {
    if v.is_finite() {
        Value::from(v)
    } else {
        Value::Null
    }
}

/// `calibration.md`: the best point and its quantities against the target.
fn write_summary(
    spec: &CalibrationSpec,
    dir: &Path,
    evals: &[Evaluation],
    b: &Evaluation,
) -> Result<()> {
    let mut s = String::new();
    let _ = writeln!(s, "# Calibration\n");
    let _ = writeln!(
        s,
        "{} evaluations ({} seeds each, {} in the initial design), {:.0} s of task time.\n",
        evals.len(),
        spec.seeds.len(),
        spec.initial_design().min(evals.len()),
        evals.iter().map(|e| e.task_time_s).sum::<f64>()
    );
    let _ = writeln!(
        s,
        "Best (by the surrogate's mean at the evaluated points): evaluation {}, distance \
         {:.4} ± {:.4}.\n",
        b.index, b.distance, b.distance_err
    );
    let _ = writeln!(s, "| knob | value |\n|---|---|");
    for (k, v) in spec.knobs.iter().zip(&b.values) {
        let _ = writeln!(s, "| `{}` | {} |", k.field, value_text(v));
    }
    let _ = writeln!(
        s,
        "\n| quantity | target | tolerance | best point |\n|---|---|---|---|"
    );
    for t in spec.targets() {
        let k = RunNumbers::COLUMNS
            .iter()
            .position(|c| *c == t.quantity)
            .expect("checked");
        let q = b.quantities[k];
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.4} ± {:.4} |",
            t.quantity, t.value, t.tolerance, q.mean, q.error
        );
    }
    write_evaluations(&mut s, spec, evals);
    write_atomic(&dir.join("calibration.md"), s.as_bytes())
}

/// The quantities of the table of every evaluation beside the targets'.
const MAP_QUANTITIES: [&str; 2] = ["axis_rotation_deg", "jammed_to_gamma"];

/// The map: every evaluation's knobs, distance, target quantities, axis
/// rotation, last jammed state and packing before shear (seed means ± seed
/// errors).
fn write_evaluations(s: &mut String, spec: &CalibrationSpec, evals: &[Evaluation]) {
    let targets: Vec<String> = spec.targets().into_iter().map(|t| t.quantity).collect();
    let quantities: Vec<usize> = targets
        .iter()
        .map(String::as_str)
        .chain(
            MAP_QUANTITIES
                .iter()
                .copied()
                .filter(|q| !targets.iter().any(|t| t == q)),
        )
        .filter_map(|q| RunNumbers::COLUMNS.iter().position(|c| *c == q))
        .collect();
    let mut header: Vec<String> = vec!["eval".into()];
    header.extend(spec.knobs.iter().map(|k| format!("`{}`", k.field)));
    header.push("distance".into());
    header.extend(
        quantities
            .iter()
            .map(|&k| RunNumbers::COLUMNS[k].to_string()),
    );
    header.extend(PACKING_COLUMNS.iter().map(|c| c.to_string()));
    let _ = writeln!(s, "\nEvery evaluation (seed mean ± seed error):\n");
    let _ = writeln!(s, "| {} |", header.join(" | "));
    let _ = writeln!(s, "|{}", "---|".repeat(header.len()));
    let some = |v: f64| v.is_finite().then_some(v);
    for e in evals {
        let mut row = vec![e.index.to_string()];
        row.extend(e.values.iter().map(value_text));
        row.push(mean_error(some(e.distance), some(e.distance_err)));
        for &k in &quantities {
            let q = e.quantities[k];
            row.push(mean_error(some(q.mean), some(q.error)));
        }
        for q in &e.packing {
            row.push(mean_error(some(q.mean), some(q.error)));
        }
        let _ = writeln!(s, "| {} |", row.join(" | "));
    }
}
