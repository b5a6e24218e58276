//! The analysis → tables → figures → report pipeline on a small stored run.
//!
//! A unit test of the crate (not in `tests/`) because it inspects what each
//! figure holds through the plotting model, which is internal.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::analysis::pipeline::{AnalysisOptions, analyse_run};
use crate::analysis::tables::Table;
use crate::presentation::figures::{self, Style};
use crate::presentation::report::{Reduction, ValueSource, write_report};
use crate::protocol::{Silent, run};
use crate::simulation::config::RunConfig;
use crate::store::RunDir;

fn pool() -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap()
}

/// A small stored run (400 disks, 21 states), made once per test binary.
fn stored_run() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = std::env::temp_dir().join(format!("softshear-pipeline-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        let mut c = RunConfig::default();
        c.packing.n = 400;
        c.packing.seed = 7;
        c.shear.gamma_max = 0.02;
        c.shear.dgamma = 1e-3;
        let n = pool().install(|| run(&c, &d, &mut Silent)).unwrap();
        assert_eq!(n, 21);
        d
    })
}

/// Copies the stored states (and config) of the run into a fresh directory,
/// so tests that write reports do not race.
fn fresh_copy(name: &str) -> PathBuf {
    let src = stored_run();
    let dst =
        std::env::temp_dir().join(format!("softshear-pipeline-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dst);
    std::fs::create_dir_all(dst.join("states")).unwrap();
    std::fs::copy(src.join("config.json"), dst.join("config.json")).unwrap();
    for k in RunDir::new(src).stored_states().unwrap() {
        let name = format!("state_{k:04}.bin");
        std::fs::copy(
            src.join("states").join(&name),
            dst.join("states").join(&name),
        )
        .unwrap();
    }
    dst
}

fn analyse_and_report(
    dir: &Path,
) -> (
    crate::analysis::pipeline::RunAnalysis,
    crate::presentation::report::ReportFiles,
) {
    pool().install(|| {
        let a = analyse_run(dir, &AnalysisOptions::default()).unwrap();
        let files = write_report(dir, &a).unwrap();
        (a, files)
    })
}

/// Columns of a CSV table, by name.
fn read_csv(path: &Path) -> BTreeMap<String, Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let mut cols: BTreeMap<String, Vec<f64>> =
        header.iter().map(|h| (h.clone(), Vec::new())).collect();
    for line in lines {
        for (h, v) in header.iter().zip(line.split(',')) {
            cols.get_mut(h).unwrap().push(v.parse().unwrap());
        }
    }
    cols
}

/// The value a report key names, read back from the tables.
fn table_value(analysis_dir: &Path, summary: &serde_json::Value, key: &str) -> f64 {
    match ValueSource::parse(key).unwrap() {
        ValueSource::Summary(path) => {
            let pointer = format!("/{}", path.replace('.', "/"));
            // A fit that has no value is `null` in summary.json: its fields
            // read as NaN.
            let fit = path.split('.').next().unwrap();
            if summary.get(fit).is_some_and(|v| v.is_null()) {
                return f64::NAN;
            }
            let v = summary
                .pointer(&pointer)
                .unwrap_or_else(|| panic!("{key} not in summary.json"));
            v.as_f64().unwrap_or(f64::NAN)
        }
        ValueSource::Table {
            table,
            column,
            reduction,
        } => {
            let cols = read_csv(&analysis_dir.join(table.file()));
            let col = &cols[column];
            let mut fin: Vec<f64> = col.iter().copied().filter(|v| v.is_finite()).collect();
            fin.sort_by(f64::total_cmp);
            match reduction {
                Reduction::Min => fin[0],
                Reduction::Max => fin[fin.len() - 1],
                Reduction::Median => fin[(fin.len() - 1) / 2],
                Reduction::MaxL1FromFirst => {
                    let steps = &cols["step"];
                    let f = &cols["f"];
                    let first: Vec<f64> = col
                        .iter()
                        .zip(steps)
                        .filter(|(_, s)| **s == steps[0])
                        .map(|(v, _)| *v)
                        .collect();
                    let df = f[1] - f[0];
                    let mut by_step: BTreeMap<u64, f64> = BTreeMap::new();
                    let mut m_in_step: BTreeMap<u64, usize> = BTreeMap::new();
                    for (v, s) in col.iter().zip(steps) {
                        let m = m_in_step.entry(*s as u64).or_insert(0);
                        *by_step.entry(*s as u64).or_insert(0.0) += (v - first[*m]).abs() * df;
                        *m += 1;
                    }
                    by_step.values().copied().fold(0.0, f64::max)
                }
            }
        }
    }
}

#[test]
fn pipeline_writes_every_table_and_figure_and_the_report_matches_the_tables() {
    let dir = fresh_copy("full");
    let (a, files) = analyse_and_report(&dir);
    let analysis = dir.join("analysis");

    // Every table, non-empty.
    assert_eq!(files.tables.len(), Table::ALL.len());
    for table in Table::ALL {
        let name = table.file();
        let p = analysis.join(name);
        let len = std::fs::metadata(&p).unwrap().len();
        assert!(len > 20, "{name} is empty");
    }

    // Every figure: the series it should hold, non-empty and finite, and
    // both files rendered.
    let figs = figures::build_all(&dir, &a).unwrap();
    let names: Vec<&str> = figs.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "fig1_stress",
            "fig2_pfn",
            "fig3_conditional",
            "fig4_params_vs_alpha",
            "fig5_params_vs_gamma",
            "fig6_an",
            "fig7_ft",
            "force_network"
        ]
    );
    assert_eq!(files.figures.len(), figs.len());
    for (fig, written) in figs.iter().zip(&files.figures) {
        assert_eq!(fig.name, written.name);
        assert!(!fig.panels.is_empty(), "{}", fig.name);
        for p in &fig.panels {
            assert!(
                !p.series.is_empty(),
                "{}: panel `{}` is empty",
                fig.name,
                p.title
            );
            for s in &p.series {
                assert!(
                    !s.points.is_empty(),
                    "{}: series `{}` is empty",
                    fig.name,
                    s.label
                );
                assert!(
                    s.is_finite(),
                    "{}: series `{}` is not finite",
                    fig.name,
                    s.label
                );
                match s.style {
                    Style::ErrorBars { .. } | Style::Band | Style::Disks => {
                        assert_eq!(s.sizes.len(), s.points.len(), "{} `{}`", fig.name, s.label)
                    }
                    Style::Bonds => assert_eq!(2 * s.sizes.len(), s.points.len()),
                    _ => {}
                }
            }
        }
        let svg = std::fs::read_to_string(&written.svg).unwrap();
        assert!(svg.starts_with("<svg"), "{}", fig.name);
        for s in fig.series() {
            if !s.label.is_empty() && p_has_legend(fig, s) {
                assert!(
                    svg.contains(&s.label),
                    "{}: legend `{}` not drawn",
                    fig.name,
                    s.label
                );
            }
        }
        let png = std::fs::read(&written.png).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{}", fig.name);
        assert!(png.len() > 5_000, "{}: PNG too small", fig.name);
    }
    // The series each figure must show.
    let labels = |name: &str| -> Vec<String> {
        figs.iter()
            .find(|f| f.name == name)
            .unwrap()
            .series()
            .map(|s| s.label.clone())
            .collect()
    };
    let fig1 = labels("fig1_stress");
    for want in [
        "a (fabric)",
        "a_n (normal force)",
        "a_t (tangential force)",
        "τ/p",
        "p",
    ] {
        assert!(fig1.iter().any(|l| l == want), "fig1 lacks {want}");
    }
    assert!(
        fig1.iter().any(|l| l.starts_with("fit m tanh")),
        "fig1 lacks the tanh fit"
    );
    let polar = figs[0]
        .panels
        .iter()
        .filter(|p| p.kind == figures::PanelKind::Polar)
        .count();
    assert_eq!(polar, 3);
    let fig2 = labels("fig2_pfn");
    assert!(fig2.iter().any(|l| l.starts_with("±σ multinomial")));
    assert!(fig2.iter().any(|l| l.starts_with("joint fit integrated")));
    assert!(fig2.iter().any(|l| l.starts_with("Bessel form")));
    assert!(figs[1].panels[0].y.log, "fig2 is log-linear");
    assert_eq!(figs[2].panels.len(), 2, "fig3: linear and log-linear");
    assert!(figs[2].panels[1].y.log);
    assert!(
        labels("fig4_params_vs_alpha")
            .iter()
            .any(|l| l.starts_with("b₀[1 + a_b"))
    );
    // A fit across states is drawn exactly when the data determine it; at
    // 400 disks a_b jumps within the first strain step, and the report says
    // why it has no value.
    let fig5 = labels("fig5_params_vs_gamma");
    assert_eq!(
        fig5.iter().any(|l| l.starts_with("fit m tanh(nγ)")),
        a.ab_fit.is_some()
    );
    assert_eq!(
        fig5.iter().any(|l| l.starts_with("fit (per-bin b)")),
        a.ab_bins_fit.is_some()
    );
    let report = std::fs::read_to_string(&files.report).unwrap();
    for (fit, what) in [
        (&a.ab_fit, "a_b tanh fit"),
        (&a.stress_ratio_fit, "τ/p tanh fit"),
    ] {
        assert_eq!(
            fit.is_none(),
            report.contains(&format!("**No value:** {what}")),
            "{what}"
        );
    }
    assert!(
        a.stress_ratio_fit.is_some(),
        "τ/p saturates within γ ≤ 0.02"
    );
    assert!(labels("fig6_an").iter().any(|l| l == "identity"));
    assert_eq!(figs[6].panels.len(), 2, "fig7 has its inset");

    // The report: every figure, and every number equal to the tables'.
    let md = std::fs::read_to_string(&files.report).unwrap();
    for f in &files.figures {
        assert!(
            md.contains(&format!("figures/{}.png", f.name)),
            "{}",
            f.name
        );
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(analysis.join("summary.json")).unwrap())
            .unwrap();
    let mut checked = 0;
    for line in md.lines() {
        // | quantity | value | paper | `key` |, read from the right (the
        // quantity may hold escaped pipes).
        let cells: Vec<&str> = line.trim_end().rsplitn(5, '|').map(str::trim).collect();
        if cells.len() != 5 || !cells[0].is_empty() || !cells[1].starts_with('`') {
            continue;
        }
        let cells = [cells[4], "", cells[3], cells[2], cells[1]];
        let key = cells[4].trim_matches('`');
        let printed: f64 = if cells[2] == "NaN" {
            f64::NAN
        } else {
            cells[2]
                .parse()
                .unwrap_or_else(|_| panic!("`{}` is not a number", cells[2]))
        };
        let table = table_value(&analysis, &summary, key);
        if table.is_nan() {
            assert!(printed.is_nan(), "{key}: report {printed}, tables NaN");
        } else {
            let tol = 1e-3 * table.abs() + 1e-12;
            assert!(
                (printed - table).abs() <= tol,
                "{key}: report {printed}, tables {table}"
            );
        }
        checked += 1;
    }
    assert!(checked >= 30, "only {checked} values checked");
}

/// Whether the panel holding `s` draws a legend.
fn p_has_legend(fig: &figures::Figure, s: &figures::Series) -> bool {
    fig.panels
        .iter()
        .find(|p| p.series.iter().any(|x| std::ptr::eq(x, s)))
        .is_some_and(|p| {
            p.legend != figures::Legend::None && p.kind == figures::PanelKind::Cartesian
        })
}

#[test]
fn rerunning_the_pipeline_gives_identical_files() {
    let dir = fresh_copy("rerun");
    let read_all = |dir: &Path| -> Vec<(PathBuf, Vec<u8>)> {
        let mut out = Vec::new();
        for sub in ["analysis", "figures"] {
            let mut names: Vec<PathBuf> = std::fs::read_dir(dir.join(sub))
                .unwrap()
                .map(|e| e.unwrap().path())
                .collect();
            names.sort();
            for p in names {
                let bytes = std::fs::read(&p).unwrap();
                out.push((p, bytes));
            }
        }
        out.push((
            dir.join("report.md"),
            std::fs::read(dir.join("report.md")).unwrap(),
        ));
        out
    };
    analyse_and_report(&dir);
    let first = read_all(&dir);
    analyse_and_report(&dir);
    let second = read_all(&dir);
    assert_eq!(first.len(), second.len());
    for ((p, a), (_, b)) in first.iter().zip(&second) {
        assert!(a == b, "{} differs between runs", p.display());
    }
    // No temporary files left behind.
    assert!(
        first
            .iter()
            .all(|(p, _)| !p.to_string_lossy().ends_with(".tmp"))
    );
}
