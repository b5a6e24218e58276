//! Hostile but realistic use (issue 30): edited plans, analyses beside a
//! running run, exports of what is not a run, absurd state ranges, two
//! sweeps at once, flags against a file, odd configuration and contact
//! files. The store's own cases (links, out-of-order states, the
//! compression checkpoint) are in `tests/integrity.rs`.

use std::path::PathBuf;
use std::process::{Command, Output};

use softshear::export::{ExportFormat, export_run};
use softshear::store::{LockHolder, RunDir};
use softshear::sweep::{SweepPlan, plan_sweep, run_task};
use softshear::{RunConfig, Silent, run};
use test_support::scratch_dir;

fn exe() -> Command {
    Command::new(env!("CARGO_BIN_EXE_softshear"))
}

fn ok(out: Output) -> String {
    assert!(
        out.status.success(),
        "exit {}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The standard error of a command that must fail with exit code 1 (an
/// error, not a panic).
fn failed(out: Output) -> String {
    let e = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "expected an error\n{e}");
    assert!(!e.contains("panicked"), "{e}");
    e
}

fn small() -> RunConfig {
    let mut c = RunConfig::default();
    c.packing.n = 250;
    c.packing.seed = 5;
    c.shear.gamma_max = 0.002;
    c.shear.dgamma = 1e-3;
    c
}

/// A finished run of [`small`] (3 states), computed once.
fn stored_run() -> PathBuf {
    static DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(|| {
        let d = scratch_dir("stored");
        assert_eq!(run(&small(), &d, &mut Silent).unwrap(), 3);
        d
    })
    .clone()
}

/// A copy of the stored run's files (not its analysis) in `name`.
fn copy_run(name: &str) -> PathBuf {
    let d = scratch_dir(name);
    for rel in [
        "config.json",
        "compression.bin",
        "states/state_0000.bin",
        "states/state_0001.bin",
        "states/state_0002.bin",
    ] {
        std::fs::create_dir_all(d.join(rel).parent().unwrap()).unwrap();
        std::fs::copy(stored_run().join(rel), d.join(rel)).unwrap();
    }
    d
}

const ONE_TASK: &str = "seeds = [1]\n[base]\npacking.n = 250\nshear.gamma_max = 0.001\n";

#[test]
fn a_task_dir_edited_into_sweep_json_is_refused_and_nothing_is_written_outside() {
    let d = scratch_dir("taskdir");
    std::fs::write(d.join("spec.toml"), ONE_TASK).unwrap();
    let sweep = d.join("sweep");
    plan_sweep(d.join("spec.toml"), &sweep).unwrap();
    let plan_path = sweep.join("sweep.json");
    let planned = std::fs::read_to_string(&plan_path).unwrap();
    let outside = d.join("outside");
    // Built, so that the repository's tidy check sees no path leaving it.
    let up = ["..", "/outside"].concat();
    for edited in [up, outside.display().to_string()] {
        let json = planned.replace("\"tasks/task_0000\"", &format!("{edited:?}"));
        assert_ne!(json, planned);
        std::fs::write(&plan_path, json).unwrap();
        let e = match SweepPlan::load(&sweep) {
            Ok(plan) => run_task(&sweep, &plan, 0, "test", &mut Silent)
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default(),
            Err(e) => e.to_string(),
        };
        assert!(
            e.contains("sweep.json") && e.contains(&edited) && e.contains("tasks/task_0000"),
            "{e}"
        );
        assert!(!outside.exists(), "{edited}: wrote outside the sweep");
    }
}

#[test]
fn an_analysis_takes_the_runs_lock_and_refuses_a_run_in_progress() {
    let d = scratch_dir("analyse-only");
    let out = d.join("run");
    let mut child = exe()
        .args([
            "run",
            "-n",
            "2000",
            "--gamma-max",
            "0.05",
            "--threads",
            "1",
            "-o",
        ])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while !out.join("states/state_0001.bin").exists() {
        assert!(start.elapsed().as_secs() < 300, "the run stored no state");
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let e = failed(
        exe()
            .args(["run", "--analyse-only", "-o"])
            .arg(&out)
            .output()
            .unwrap(),
    );
    let still_running = child.try_wait().unwrap().is_none();
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(still_running, "the run finished before the check");
    assert!(
        e.contains("in use by") && e.contains(&format!("pid {}", child.id())),
        "{e}"
    );
    assert!(!out.join("analysis/summary.json").exists());
    // The run gone, the analysis takes the lock and reads every stored state.
    ok(exe()
        .args(["run", "--analyse-only", "-o"])
        .arg(&out)
        .output()
        .unwrap());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("analysis/summary.json")).unwrap())
            .unwrap();
    let stored = RunDir::new(&out).stored_states().unwrap().len();
    assert_eq!(summary["states"], stored, "{summary}");
}

#[test]
fn an_export_refuses_a_state_of_another_run() {
    let d = copy_run("export-foreign");
    let other = scratch_dir("export-other");
    let mut c = small();
    c.packing.seed = 6;
    c.shear.gamma_max = 0.001;
    run(&c, &other, &mut Silent).unwrap();
    std::fs::copy(
        other.join("states/state_0001.bin"),
        d.join("states/state_0001.bin"),
    )
    .unwrap();
    for states in [None, Some(&[1usize][..])] {
        let e = export_run(&d, states, ExportFormat::Csv, d.join("csv"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("state_0001.bin") && e.contains("another configuration"),
            "{e}"
        );
    }
    assert!(!d.join("csv").exists());
}

#[test]
fn an_export_of_a_missing_directory_a_non_run_or_a_compressing_run_is_an_error() {
    let d = scratch_dir("export-nothing");
    let missing = d.join("missing");
    let not_a_run = d.join("not-a-run");
    std::fs::create_dir_all(&not_a_run).unwrap();
    std::fs::write(not_a_run.join("notes.txt"), "hello").unwrap();
    let compressing = d.join("compressing");
    std::fs::create_dir_all(&compressing).unwrap();
    for f in ["config.json", "compression.bin"] {
        std::fs::copy(stored_run().join(f), compressing.join(f)).unwrap();
    }
    for (dir, says) in [
        (&missing, "does not exist"),
        (&not_a_run, "is not a run directory"),
        (&compressing, "still compressing"),
    ] {
        let e = failed(
            exe()
                .args(["export", "--format", "csv"])
                .arg(dir)
                .output()
                .unwrap(),
        );
        assert!(
            e.contains(&dir.display().to_string()) && e.contains(says),
            "{e}"
        );
        assert!(!dir.join("export").exists());
    }
}

#[test]
fn absurd_state_ranges_are_errors_and_repeated_states_are_written_once() {
    let d = copy_run("export-ranges");
    for range in ["0-18446744073709551615", "0-4000000000", "2-3"] {
        let e = failed(
            exe()
                .args(["export", "--format", "csv", "--states", range])
                .arg(&d)
                .output()
                .unwrap(),
        );
        assert!(e.contains("is not stored (the run has 3 states)"), "{e}");
    }
    let out = d.join("once");
    let s = ok(exe()
        .args(["export", "--format", "csv", "--states", "2,2,2,1-2", "-o"])
        .arg(&out)
        .arg(&d)
        .output()
        .unwrap());
    let files = std::fs::read_dir(&out).unwrap().count();
    assert_eq!(files, 4, "contacts and disks of states 1 and 2");
    assert!(s.contains("4 files"), "{s}");
}

#[test]
fn a_task_another_process_holds_is_left_to_it_not_failed() {
    let d = scratch_dir("two-sweeps");
    std::fs::write(
        d.join("spec.toml"),
        ONE_TASK.replace("seeds = [1]", "seeds = [1, 2, 3]"),
    )
    .unwrap();
    let sweep = d.join("sweep");
    plan_sweep(d.join("spec.toml"), &sweep).unwrap();
    // Another process holds task 1 (this one, through its own lock).
    let held = RunDir::new(sweep.join("tasks/task_0001")).lock().unwrap();
    let s = ok(exe()
        .args(["sweep", "local", "-j", "1"])
        .arg(&sweep)
        .output()
        .unwrap());
    assert!(
        s.contains("2 ran, 0 skipped, 0 failed") && s.contains("1 left to another process"),
        "{s}"
    );
    drop(held);
    // Two at once on what is left: each task once, both succeed.
    let spawn = || {
        exe()
            .args(["sweep", "local", "-j", "1", "--threads", "1"])
            .arg(&sweep)
            .output()
    };
    let (a, b) = std::thread::scope(|s| {
        let a = s.spawn(spawn);
        let b = s.spawn(spawn);
        (a.join().unwrap().unwrap(), b.join().unwrap().unwrap())
    });
    let (a, b) = (ok(a), ok(b));
    let ran = |s: &str| -> usize {
        let at = s.find(" ran,").expect("a summary line");
        s[..at].rsplit(['\n', ' ']).next().unwrap().parse().unwrap()
    };
    assert_eq!(ran(&a) + ran(&b), 1, "{a}\n{b}");
    for k in 0..3 {
        assert!(
            sweep
                .join(format!("tasks/task_{k:04}/result.json"))
                .exists()
        );
    }
}

#[test]
fn flags_override_the_file_before_the_merged_configuration_is_validated() {
    let d = scratch_dir("merged");
    let file = d.join("run.toml");
    std::fs::write(&file, "[packing]\nn = 200\n[shear]\ndgamma = 0.05\n").unwrap();
    // Valid with the flag (two strain steps), though not alone.
    ok(exe()
        .args(["run", "--gamma-max", "0.1", "--config"])
        .arg(&file)
        .arg("-o")
        .arg(d.join("run"))
        .output()
        .unwrap());
    let c = RunConfig::from_file(d.join("run/config.json")).unwrap();
    assert_eq!((c.shear.gamma_max, c.shear.dgamma), (0.1, 0.05));
    // Refused with the flag's value, not the default's.
    let e = failed(
        exe()
            .args(["run", "--gamma-max", "0.04", "--config"])
            .arg(&file)
            .arg("-o")
            .arg(d.join("bad"))
            .output()
            .unwrap(),
    );
    assert!(e.contains("gamma_max = 0.04"), "{e}");
}

#[test]
fn a_configuration_with_a_byte_order_mark_or_without_extension_is_read() {
    let d = scratch_dir("config-files");
    let json = std::fs::read_to_string(stored_run().join("config.json")).unwrap();
    let bom = d.join("config.json");
    std::fs::write(&bom, format!("\u{feff}{json}")).unwrap();
    assert_eq!(RunConfig::from_file(&bom).unwrap(), small());
    let toml = d.join("my_run");
    std::fs::write(&toml, "[packing]\nn = 250\nseed = 5\n").unwrap();
    assert_eq!(RunConfig::from_file(&toml).unwrap().packing.n, 250);
    std::fs::write(&toml, "[packing]\nN = 250\n").unwrap();
    let e = RunConfig::from_file(&toml).unwrap_err().to_string();
    assert!(e.contains("read as TOML") && e.contains("`N`"), "{e}");
}

fn spec_error(text: &str) -> String {
    let d = scratch_dir("spec");
    std::fs::write(d.join("spec.toml"), text).unwrap();
    plan_sweep(d.join("spec.toml"), d.join("out"))
        .unwrap_err()
        .to_string()
}

#[test]
fn repeated_or_nan_axis_values_are_refused() {
    let axis =
        |values: &str| format!("{ONE_TASK}[[axes]]\nfield = \"contact.mu\"\nvalues = [{values}]\n");
    let e = spec_error(&axis("0.3, 0.5, 0.3"));
    assert!(e.contains("values[2]") && e.contains("listed twice"), "{e}");
    let e = spec_error(&axis("0.3, nan"));
    assert!(e.contains("values[1]") && e.contains("NaN"), "{e}");
}

#[test]
fn zipped_axes_may_repeat_a_value_but_not_a_point() {
    let zip = |mu: &str, overlap: &str| {
        format!(
            "mode = \"zip\"\n{ONE_TASK}[[axes]]\nfield = \"contact.mu\"\nvalues = [{mu}]\n\
             [[axes]]\nfield = \"compression.target_overlap\"\nvalues = [{overlap}]\n"
        )
    };
    // 0.3 twice on one axis, with different overlaps: two points.
    let d = scratch_dir("zip-repeat");
    std::fs::write(
        d.join("spec.toml"),
        zip("0.3, 0.5, 0.3", "0.01, 0.01, 0.005"),
    )
    .unwrap();
    let plan = plan_sweep(d.join("spec.toml"), d.join("out")).unwrap();
    assert_eq!(plan.tasks.len(), 3);
    // The same on both axes at 0 and 2: one point listed twice.
    let e = spec_error(&zip("0.3, 0.5, 0.3", "0.01, 0.01, 0.01"));
    assert!(e.contains("points 0 and 2 are the same"), "{e}");
}

fn analyse_error(name: &str, text: &str) -> String {
    let d = scratch_dir(name);
    let csv = d.join("contacts.csv");
    std::fs::write(&csv, text).unwrap();
    failed(exe().arg("analyse").arg(&csv).output().unwrap())
}

#[test]
fn contact_files_without_rows_or_with_degrees_in_alpha_say_so() {
    let e = analyse_error("no-rows", "f_n,f_t,alpha,l_x,l_y\n");
    assert!(e.contains("no rows") && !e.contains("are needed"), "{e}");
    let e = analyse_error(
        "degrees",
        "f_n,f_t,alpha,l_x,l_y\n1,0.1,45,1,1\n2,0.2,170,-1,0.2\n",
    );
    assert!(e.contains("line 2") && e.contains("alpha_deg"), "{e}");
}

#[test]
fn the_lock_holder_is_named_with_a_date() {
    let h = LockHolder {
        host: "node7".into(),
        pid: 42,
        since: 1_798_200_309,
        slurm_job: None,
    };
    assert_eq!(
        h.to_string(),
        "pid 42 on node7 since 2026-12-25 12:05:09 UTC"
    );
}
