//! The figure of a sweep axis: every pooled number against the swept value.

use super::plan::SweepPlan;
use super::summary::{PointSummary, value_text};
use crate::presentation::figures::{Axis, C, Figure, Legend, Series, Style, panel};

/// The numbers drawn, as (index in [`crate::sweep::RunNumbers::COLUMNS`], label).
const PANELS: [(usize, &str); 9] = [
    (0, "m of τ/p = m tanh(γ/γ₀)"),
    (1, "γ₀ of τ/p"),
    (2, "m of a_b = m tanh(nγ)"),
    (3, "n of a_b"),
    (4, "a_t/a_n at saturation"),
    (5, "δ at saturation"),
    (6, "max principal-axis rotation (°)"),
    (9, "jammed up to γ"),
    (10, "distance from the paper"),
];

/// One figure for axis `k` of the sweep: a panel per number, the points'
/// means with seed-to-seed standard errors against the axis value, one
/// series per combination of the other axes' values. Non-numeric values
/// are placed at their position in the axis's list.
pub fn sweep_axis(plan: &SweepPlan, points: &[PointSummary], k: usize) -> Figure {
    let axis = &plan.spec.axes[k];
    let numeric = axis.values.iter().all(|v| v.is_number());
    let x_of = |v: &serde_json::Value| -> f64 {
        if numeric {
            v.as_f64().unwrap_or(f64::NAN)
        } else {
            axis.values
                .iter()
                .position(|a| a == v)
                .map_or(f64::NAN, |i| i as f64)
        }
    };
    let x_label = if numeric {
        axis.field.clone()
    } else {
        let names: Vec<String> = axis
            .values
            .iter()
            .enumerate()
            .map(|(i, v)| format!("{i}: {}", value_text(v)))
            .collect();
        format!("{} ({})", axis.field, names.join(", "))
    };
    // Groups: the values of the other axes.
    let others = |p: &PointSummary| -> Vec<String> {
        p.values
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != k)
            .map(|(i, v)| format!("{} = {}", plan.spec.axes[i].field, value_text(v)))
            .collect()
    };
    let mut groups: Vec<Vec<String>> = Vec::new();
    for p in points {
        let g = others(p);
        if !groups.contains(&g) {
            groups.push(g);
        }
    }
    let (cols, rows) = (5, 2);
    let panels = PANELS
        .iter()
        .enumerate()
        .map(|(slot, &(number, title))| {
            let (c, r) = ((slot % cols) as f64, (slot / cols) as f64);
            let area = [
                c / cols as f64,
                0.06 + r * 0.94 / rows as f64,
                (c + 1.0) / cols as f64,
                0.06 + (r + 1.0) * 0.94 / rows as f64,
            ];
            let mut p = panel(area, title, Axis::linear(x_label.clone()), Axis::linear(""));
            p.legend = if groups.len() > 1 && slot == 0 {
                Legend::UpperRight
            } else {
                Legend::None
            };
            for (g, group) in groups.iter().enumerate() {
                let mut pts = Vec::new();
                let mut err = Vec::new();
                for q in points.iter().filter(|q| &others(q) == group) {
                    let n = &q.numbers[number];
                    if let Some(mean) = n.mean {
                        pts.push([x_of(&q.values[k]), mean]);
                        err.push(n.error.unwrap_or(0.0));
                    }
                }
                let s = Series::new(
                    group.join(", "),
                    Style::ErrorBars { filled: true },
                    C[g % C.len()],
                    pts,
                )
                .with_sizes(err);
                p.series.push(s);
            }
            p
        })
        .collect();
    let stem: String = axis
        .field
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    Figure {
        name: format!("sweep_{stem}"),
        title: format!(
            "sweep over {} (means ± seed-to-seed standard errors)",
            axis.field
        ),
        caption: format!(
            "Each run's fitted numbers against `{}`, mean over seeds with standard errors.",
            axis.field
        ),
        size: (2000, 900),
        panels,
    }
}
