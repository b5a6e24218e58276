//! `softshear analyse`: contact data from CSV go through the same analysis
//! as a simulated run, and give its numbers back.

use std::fmt::Debug;
use std::path::{Path, PathBuf};
use std::process::Command;

use softshear::contact_data::{ContactDataOptions, analyse_contact_data};
use softshear::export::{ExportFormat, export_run};
use softshear::store::{RunDir, field_names};
use softshear::tables::{
    AnisotropyRow, ConditionalRow, FtRatioRow, ImpliedAnRow, ParamsVsAlphaRow, ParamsVsGammaRow,
    PfnRow, PftRow, PolarRow, Table, TableRow, write_tables,
};
use softshear::{AnalysisOptions, RunConfig, Silent, analyse_run, run};
use test_support::scratch;

fn stored_run() -> PathBuf {
    static DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(|| {
        let d = scratch("stored-run");
        let mut c = RunConfig::default();
        c.packing.n = 600;
        c.packing.seed = 4;
        c.shear.gamma_max = 0.006;
        c.shear.dgamma = 1e-3;
        assert_eq!(run(&c, &d, &mut Silent).unwrap(), 7);
        export_run(&d, None, ExportFormat::Csv, d.join("csv")).unwrap();
        d
    })
    .clone()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1e-300)
}

#[test]
fn exported_contacts_analyse_to_the_runs_numbers() {
    let dir = stored_run();
    let area = RunDir::new(&dir).load_state(0).unwrap().cell.area();
    let sim = analyse_run(&dir, &AnalysisOptions::default()).unwrap();
    let csv = analyse_contact_data(
        &dir.join("csv"),
        &ContactDataOptions {
            area: Some(area),
            particles: Some(600),
            ..Default::default()
        },
        &AnalysisOptions::default(),
    )
    .unwrap();
    assert_eq!(csv.states.len(), sim.states.len());
    for (a, b) in sim.states.iter().zip(&csv.states) {
        assert_eq!(a.gamma, b.gamma);
        assert_eq!(a.contacts, b.contacts);
        // The stress from the branch vectors, summed in another order.
        assert!(
            rel(a.pressure, b.pressure) < 1e-12,
            "{} {}",
            a.pressure,
            b.pressure
        );
        assert!(rel(a.stress_ratio, b.stress_ratio) < 1e-9);
        assert!(rel(a.z, b.z) < 1e-15);
        assert!(rel(a.mean_overlap, b.mean_overlap) < 1e-12);
        assert!((a.sliding_fraction - b.sliding_fraction).abs() < 1e-15);
        assert!(rel(a.tensor.a_n, b.tensor.a_n) < 1e-9);
        assert_eq!(a.p_fn, b.p_fn);
        let (ja, jb) = (a.joint.as_ref().unwrap(), b.joint.as_ref().unwrap());
        assert!(rel(ja.params.a_b, jb.params.a_b) < 1e-6);
    }
    match (&sim.stress_ratio_fit, &csv.stress_ratio_fit) {
        (Some(a), Some(b)) => assert!(rel(a.gamma0, b.gamma0) < 1e-6),
        (a, b) => assert_eq!(a.is_some(), b.is_some()),
    }
}

#[test]
fn a_csv_written_by_pandas_runs_through_the_command() {
    let dir = stored_run();
    let src = dir.join("csv").join("contacts_0006.csv");
    let out = dir.join("pandas");
    std::fs::create_dir_all(&out).unwrap();
    let written = out.join("gamma0.006_pandas.csv");
    // pandas' default to_csv: an unnamed index column, its own float text.
    let script = format!(
        "import pandas as pd\n\
         c = pd.read_csv(r'{}')\n\
         c = c.drop(columns=['gamma'])\n\
         c.to_csv(r'{}', sep=';')\n",
        src.display(),
        written.display()
    );
    let ok = Command::new("python3")
        .args(["-c", "import pandas"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        test_support::outside_tool_missing(
            "python3 with pandas is not available (python3 -m pip install pandas)",
        );
        return;
    }
    let py = Command::new("python3")
        .args(["-c", &script])
        .output()
        .unwrap();
    assert!(
        py.status.success(),
        "{}",
        String::from_utf8_lossy(&py.stderr)
    );
    let report_dir = out.join("analysis");
    let cmd = Command::new(env!("CARGO_BIN_EXE_softshear"))
        .arg("analyse")
        .arg(&written)
        .arg("-o")
        .arg(&report_dir)
        .output()
        .unwrap();
    assert!(
        cmd.status.success(),
        "{}",
        String::from_utf8_lossy(&cmd.stderr)
    );
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(report_dir.join("analysis").join("summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(summary["states"], 1);
    assert!(report_dir.join("report.md").exists());
    assert!(report_dir.join("figures").join("fig2_pfn.svg").exists());
    // The same state as read from our own file, up to pandas' float text;
    // the strain now comes from the file name.
    let ours = analyse_contact_data(&src, &Default::default(), &Default::default()).unwrap();
    let theirs = analyse_contact_data(&written, &Default::default(), &Default::default()).unwrap();
    let (a, b) = (&ours.states[0], &theirs.states[0]);
    assert_eq!(b.gamma, 0.006);
    assert_eq!(a.contacts, b.contacts);
    assert_eq!(a.p_fn, b.p_fn);
    assert!(rel(a.stress_ratio, b.stress_ratio) < 1e-12);
    assert!(rel(a.tensor.a_t, b.tensor.a_t) < 1e-12);
}

#[test]
fn missing_branch_vectors_and_mixed_strains_are_named() {
    let d = stored_run().join("bad");
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join("no_branch.csv");
    std::fs::write(&p, "f_n,f_t,alpha\n1,0,0\n1,0,1\n").unwrap();
    let e = analyse_contact_data(&p, &Default::default(), &Default::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("l_x") && e.contains("no_branch.csv"), "{e}");
    let p = d.join("mixed.csv");
    std::fs::write(
        &p,
        "gamma,f_n,f_t,alpha,l_x,l_y\n0,1,0,0,2,0\n0.1,1,0,1,1,1\n",
    )
    .unwrap();
    let e = analyse_contact_data(&p, &Default::default(), &Default::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("more than one value"), "{e}");
}

/// The table of record `R` in `dir`, as written for the analysis `a`: its
/// columns are the header the csv crate writes for `R` and the file's, and
/// its rows, read back into `R`, are `R::rows(a)` to the last bit (`{:?}`
/// of an f64 is its shortest round-trip text; NaN is NaN).
fn check_table<R: TableRow + Debug>(table: Table, a: &softshear::RunAnalysis, dir: &Path) {
    let name = table.file();
    assert_eq!(table.columns(), field_names::<R>(), "{name}");
    let rows = R::rows(a);
    assert!(!rows.is_empty(), "{name}");
    let mut w = csv::Writer::from_writer(Vec::new());
    w.serialize(&rows[0]).unwrap();
    let auto = String::from_utf8(w.into_inner().unwrap()).unwrap();
    assert_eq!(
        auto.lines().next(),
        Some(table.columns().join(",").as_str()),
        "{name}"
    );
    let mut r = csv::Reader::from_path(dir.join(name)).unwrap();
    assert_eq!(r.headers().unwrap(), table.columns(), "{name}");
    let back: Vec<R> = r.deserialize().collect::<Result<_, _>>().unwrap();
    assert_eq!(format!("{back:?}"), format!("{rows:?}"), "{name}");
}

#[test]
fn every_table_has_its_records_columns_and_reads_back_to_the_same_bits() {
    // Contact data: no disk count, so Z and more are NaN.
    let a = analyse_contact_data(
        &stored_run().join("csv"),
        &ContactDataOptions::default(),
        &AnalysisOptions::default(),
    )
    .unwrap();
    assert!(a.states.iter().all(|s| s.z.is_nan()));
    let out = test_support::scratch_dir("tables");
    write_tables(&a, &out).unwrap();
    check_table::<AnisotropyRow>(Table::Anisotropies, &a, &out);
    check_table::<PolarRow>(Table::Polar, &a, &out);
    check_table::<PfnRow>(Table::Pfn, &a, &out);
    check_table::<ConditionalRow>(Table::Conditional, &a, &out);
    check_table::<ParamsVsAlphaRow>(Table::ParamsVsAlpha, &a, &out);
    check_table::<ParamsVsGammaRow>(Table::ParamsVsGamma, &a, &out);
    check_table::<ImpliedAnRow>(Table::ImpliedAn, &a, &out);
    check_table::<PftRow>(Table::Pft, &a, &out);
    check_table::<FtRatioRow>(Table::FtRatio, &a, &out);
    // Every CSV table's file starts with its columns, none of them twice.
    for table in Table::ALL {
        let text = std::fs::read_to_string(out.join(table.file())).unwrap();
        if table == Table::Summary {
            assert!(table.columns().is_empty());
            // A JSON object (its NaNs are nulls, which `Summary` does not
            // read back).
            let summary: serde_json::Value = serde_json::from_str(&text).unwrap();
            assert_eq!(summary["states"], a.states.len());
            continue;
        }
        assert_eq!(
            text.lines().next(),
            Some(table.columns().join(",").as_str())
        );
        let mut names = table.columns().to_vec();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), table.columns().len(), "{}", table.file());
        assert!(table.has_column("gamma") && !table.has_column("no such column"));
    }
    std::fs::remove_dir_all(&out).unwrap();
}
