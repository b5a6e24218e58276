//! The figures of a calibration: the distance of every evaluation, and the
//! surrogate's mean over the two knobs that move it most.

use super::evaluation::Evaluation;
use super::search::Surrogate;
use super::spec::{CalibrationSpec, Scale};
use crate::presentation::figures::{Axis, C, Figure, Legend, Series, Style, panel};

/// Grid points per side of the surrogate map.
const GRID: usize = 24;
/// Colour levels of the map.
const LEVELS: usize = 8;

/// The value a unit coordinate of knob `k` is drawn at (choices at their
/// index).
fn drawn(spec: &CalibrationSpec, k: usize, u: f64) -> f64 {
    let knob = &spec.knobs[k];
    match &knob.choices {
        Some(c) => ((u * c.len() as f64) as usize).min(c.len() - 1) as f64,
        None => knob.value(u).as_f64().unwrap_or(f64::NAN),
    }
}

fn knob_axis(spec: &CalibrationSpec, k: usize) -> Axis {
    let knob = &spec.knobs[k];
    match (&knob.choices, knob.scale) {
        (Some(c), _) => {
            let names: Vec<String> = c
                .iter()
                .enumerate()
                .map(|(i, v)| format!("{i}: {}", crate::orchestration::sweep::value_text(v)))
                .collect();
            Axis::linear(format!("{} ({})", knob.field, names.join(", ")))
        }
        (None, Scale::Log) => Axis::log(knob.field.clone()),
        (None, Scale::Linear) => Axis::linear(knob.field.clone()),
    }
}

/// How much knob `k` moves the surrogate's mean: its range along `k` with
/// the other knobs at `at`.
pub fn importance(s: &Surrogate, at: &[f64], k: usize) -> f64 {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for i in 0..=GRID {
        let mut x = at.to_vec();
        x[k] = i as f64 / GRID as f64;
        let m = s.predict(&x).0;
        lo = lo.min(m);
        hi = hi.max(m);
    }
    hi - lo
}

/// Both figures of a calibration whose best point is `best`.
pub fn calibration_figures(
    spec: &CalibrationSpec,
    evals: &[Evaluation],
    surrogate: Option<&Surrogate>,
    best: Option<&Evaluation>,
) -> Vec<Figure> {
    let mut figs = vec![distance_figure(spec, evals)];
    if let (Some(s), Some(b)) = (surrogate, best) {
        figs.push(map_figure(spec, evals, s, b));
    }
    figs
}

fn distance_figure(spec: &CalibrationSpec, evals: &[Evaluation]) -> Figure {
    let mut p = panel(
        [0.0, 0.0, 1.0, 1.0],
        "distance from the target per evaluation",
        Axis::linear("evaluation"),
        Axis::log("distance D"),
    );
    let finite: Vec<&Evaluation> = evals.iter().filter(|e| e.distance > 0.0).collect();
    let initial = spec.initial_design();
    for (label, design, color) in [
        ("initial design", true, C[1]),
        ("surrogate's proposals", false, C[0]),
    ] {
        let (pts, err): (Vec<[f64; 2]>, Vec<f64>) = finite
            .iter()
            .filter(|e| (e.index < initial) == design)
            .map(|e| {
                (
                    [e.index as f64, e.distance],
                    if e.distance_err.is_finite() {
                        e.distance_err
                    } else {
                        0.0
                    },
                )
            })
            .unzip();
        p.series.push(
            Series::new(label, Style::ErrorBars { filled: true }, color, pts).with_sizes(err),
        );
    }
    let mut run_min = f64::INFINITY;
    let best_so_far: Vec<[f64; 2]> = finite
        .iter()
        .map(|e| {
            run_min = run_min.min(e.distance);
            [e.index as f64, run_min]
        })
        .collect();
    p.series.push(Series::new(
        "best so far",
        Style::Dashed,
        [0, 0, 0],
        best_so_far,
    ));
    p.legend = Legend::UpperRight;
    Figure {
        name: "calibration_distance".into(),
        title: "calibration: distance per evaluation".into(),
        caption: "The distance of every evaluation's seed means from the target (± its seed \
                  error), the initial design and the surrogate's proposals, and the lowest so far."
            .into(),
        size: (1200, 800),
        panels: vec![p],
    }
}

fn map_figure(
    spec: &CalibrationSpec,
    evals: &[Evaluation],
    s: &Surrogate,
    best: &Evaluation,
) -> Figure {
    let dim = spec.knobs.len();
    let mut order: Vec<(f64, usize)> = (0..dim).map(|k| (importance(s, &best.x, k), k)).collect();
    order.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let a = order[0].1;
    let second = order.get(1).map(|o| o.1);
    let y_axis = match second {
        Some(b) => knob_axis(spec, b),
        None => Axis::log("surrogate's mean of D"),
    };
    let mut p = panel(
        [0.0, 0.0, 1.0, 1.0],
        "surrogate's mean of the distance (other knobs at the best point)",
        knob_axis(spec, a),
        y_axis,
    );
    match second {
        Some(b) => {
            let mut cells = Vec::new();
            for i in 0..GRID {
                for j in 0..GRID {
                    let mut x = best.x.clone();
                    x[a] = (i as f64 + 0.5) / GRID as f64;
                    x[b] = (j as f64 + 0.5) / GRID as f64;
                    let d = s.predict(&x).0.exp();
                    cells.push(([drawn(spec, a, x[a]), drawn(spec, b, x[b])], d));
                }
            }
            let mut sorted: Vec<f64> = cells.iter().map(|c| c.1).collect();
            sorted.sort_by(f64::total_cmp);
            let edge = |l: usize| sorted[(l * (sorted.len() - 1)) / LEVELS];
            for l in 0..LEVELS {
                let (lo, hi) = (edge(l), edge(l + 1));
                let pts: Vec<[f64; 2]> = cells
                    .iter()
                    .filter(|c| c.1 >= lo && (c.1 < hi || (l + 1 == LEVELS && c.1 <= hi)))
                    .map(|c| c.0)
                    .collect();
                let t = l as f64 / (LEVELS - 1) as f64;
                // Dark blue (low D) to light yellow (high D).
                let color = [
                    (20.0 + 230.0 * t) as u8,
                    (40.0 + 190.0 * t) as u8,
                    (120.0 - 60.0 * t) as u8,
                ];
                p.series.push(Series::new(
                    format!("D {lo:.3}–{hi:.3}"),
                    Style::Markers { filled: true },
                    color,
                    pts,
                ));
            }
            let pts: Vec<[f64; 2]> = evals
                .iter()
                .map(|e| [drawn(spec, a, e.x[a]), drawn(spec, b, e.x[b])])
                .collect();
            p.series.push(Series::new(
                "evaluated",
                Style::Markers { filled: false },
                [0, 0, 0],
                pts,
            ));
            p.series.push(Series::new(
                "best",
                Style::Markers { filled: true },
                [200, 0, 0],
                vec![[drawn(spec, a, best.x[a]), drawn(spec, b, best.x[b])]],
            ));
        }
        None => {
            let curve: Vec<[f64; 2]> = (0..=4 * GRID)
                .map(|i| {
                    let u = i as f64 / (4 * GRID) as f64;
                    [drawn(spec, a, u), s.predict(&[u]).0.exp()]
                })
                .collect();
            p.series
                .push(Series::new("surrogate's mean", Style::Line, C[0], curve));
            let pts: Vec<[f64; 2]> = evals
                .iter()
                .filter(|e| e.distance > 0.0)
                .map(|e| [drawn(spec, a, e.x[a]), e.distance])
                .collect();
            p.series.push(Series::new(
                "evaluated",
                Style::Markers { filled: false },
                [0, 0, 0],
                pts,
            ));
        }
    }
    p.legend = Legend::UpperRight;
    Figure {
        name: "calibration_surrogate".into(),
        title: "calibration: the surrogate of the distance".into(),
        caption: "The Gaussian-process surrogate's mean of D over the two knobs that move it \
                  most (the others at the best point), the evaluated points and the best one."
            .into(),
        size: (1200, 900),
        panels: vec![p],
    }
}
