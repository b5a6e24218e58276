//! Sweeps: spec expansion and task order, bad input, task assignment, and
//! the merged tables against numbers recomputed from the tasks' results,
//! for every shear protocol; the protocol itself as a swept field.

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use softshear::store::LockState;
use softshear::store::RunDir;
use softshear::sweep::{
    LocalOptions, SweepPlan, SweepSpec, TaskDir, TaskOutcome, TaskStatus, assignment, merge_sweep,
    plan_sweep, run_local, run_task,
};
use softshear::{Error, RunConfig, ShearProtocol, Silent};
use test_support::scratch_dir;

/// Every shear protocol.
const PROTOCOLS: [ShearProtocol; 3] = [
    ShearProtocol::PureShear,
    ShearProtocol::SimpleShear,
    ShearProtocol::BIAXIAL,
];

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const SMALL: &str = "seeds = [1, 2]\n\n[base]\npacking.n = 300\nshear.gamma_max = 0.002\n\n\
                     [[axes]]\nfield = \"contact.mu\"\nvalues = [0.3, 0.5]\n";

/// [`SMALL`] with the base sheared by `protocol` (pure shear: [`SMALL`]).
fn small_spec(protocol: ShearProtocol) -> String {
    match protocol {
        ShearProtocol::PureShear => SMALL.to_string(),
        p => SMALL.replace(
            "[base]\n",
            &format!("[base]\nshear.protocol = \"{}\"\n", p.name()),
        ),
    }
}

fn spec_error(text: &str) -> String {
    let d = scratch_dir("bad");
    let spec = write(&d, "spec.toml", text);
    let e = plan_sweep(&spec, d.join("out")).unwrap_err().to_string();
    assert!(e.contains("spec.toml"), "the error names the file: {e}");
    assert!(!d.join("out").exists(), "nothing written for a bad spec");
    e
}

#[test]
fn grid_and_zip_orders_are_stable() {
    let grid: SweepSpec = toml::from_str(
        "seeds = [5, 6]\n[[axes]]\nfield = \"contact.mu\"\nvalues = [0.1, 0.2]\n\
         [[axes]]\nfield = \"contact.kt_ratio\"\nvalues = [0.25, 0.5, 1.0]\n",
    )
    .unwrap();
    let runs = grid.expand("g.toml".as_ref()).unwrap();
    let got: Vec<(f64, f64, u64)> = runs
        .iter()
        .map(|r| (r.config.contact.mu, r.config.contact.kt_ratio, r.seed))
        .collect();
    let mut want = Vec::new();
    for mu in [0.1, 0.2] {
        for kt in [0.25, 0.5, 1.0] {
            for s in [5, 6] {
                want.push((mu, kt, s));
            }
        }
    }
    assert_eq!(got, want);
    assert!(runs.iter().all(|r| r.config.packing.seed == r.seed));
    assert_eq!(runs.iter().map(|r| r.point).max(), Some(5));
    let mut zip = grid.clone();
    zip.mode = softshear::sweep::Combine::Zip;
    zip.axes[1].values.pop();
    let runs = zip.expand("z.toml".as_ref()).unwrap();
    let got: Vec<(f64, f64)> = runs
        .iter()
        .map(|r| (r.config.contact.mu, r.config.contact.kt_ratio))
        .collect();
    assert_eq!(got, [(0.1, 0.25), (0.1, 0.25), (0.2, 0.5), (0.2, 0.5)]);
    // Everything not swept is the base (here: the defaults).
    let mut expect = RunConfig::default();
    expect.contact.mu = 0.2;
    expect.contact.kt_ratio = 0.5;
    expect.packing.seed = 6;
    assert_eq!(runs[3].config, expect);
}

#[test]
fn bad_specs_name_the_file_and_the_field() {
    let e = spec_error("seeds = [1]\ncolour = \"red\"\n");
    assert!(e.contains("unknown field `colour`"), "{e}");
    let e = spec_error("[base]\npacking.radius = 2\n");
    assert!(e.contains("base") && e.contains("radius"), "{e}");
    let e = spec_error("[[axes]]\nfield = \"contact.muu\"\nvalues = [0.1]\n");
    assert!(e.contains("axes[0].field") && e.contains("muu"), "{e}");
    assert!(e.contains("kt_ratio"), "lists the fields that exist: {e}");
    let e = spec_error("[[axes]]\nfield = \"contact.mu\"\nvalues = []\n");
    assert!(
        e.contains("axes[0].values") && e.contains("no values"),
        "{e}"
    );
    let e = spec_error("[[axes]]\nfield = \"packing.n\"\nvalues = [300, \"many\"]\n");
    assert!(e.contains("axes[0].values[1]"), "{e}");
    let e = spec_error("[[axes]]\nfield = \"contact.mu\"\nvalues = [0.1, -1.0]\n");
    assert!(e.contains("axes[0].values[1]") && e.contains("mu"), "{e}");
    let e = spec_error("seeds = []\n");
    assert!(e.contains("`seeds`"), "{e}");
    let e = spec_error("seeds = [1, 1]\n");
    assert!(e.contains("twice"), "{e}");
    let e = spec_error(
        "mode = \"zip\"\n[[axes]]\nfield = \"contact.mu\"\nvalues = [0.1, 0.2]\n\
         [[axes]]\nfield = \"contact.kt_ratio\"\nvalues = [0.5]\n",
    );
    assert!(e.contains("`axes`") && e.contains("equally many"), "{e}");
    let e = spec_error("seeds = [1]\nmode = \"diagonal\"\n");
    assert!(e.contains("diagonal"), "{e}");
}

#[test]
fn a_directory_of_another_sweep_is_refused_untouched() {
    let d = scratch_dir("refuse");
    let spec = write(&d, "a.toml", SMALL);
    let out = d.join("sweep");
    let plan = plan_sweep(&spec, &out).unwrap();
    assert_eq!(plan.tasks.len(), 4);
    let before = std::fs::read(out.join("sweep.json")).unwrap();
    // The same spec again: accepted, nothing changes.
    assert_eq!(plan_sweep(&spec, &out).unwrap(), plan);
    let other = write(&d, "b.toml", &SMALL.replace("0.5]", "0.6]"));
    let e = plan_sweep(&other, &out).unwrap_err();
    assert!(matches!(e, Error::Sweep { .. }), "{e}");
    assert!(e.to_string().contains("another sweep"), "{e}");
    assert_eq!(std::fs::read(out.join("sweep.json")).unwrap(), before);
    // A directory with other files in it.
    let busy = d.join("busy");
    std::fs::create_dir_all(&busy).unwrap();
    write(&busy, "notes.txt", "mine");
    let e = plan_sweep(&spec, &busy).unwrap_err().to_string();
    assert!(e.contains("not empty"), "{e}");
    assert!(!busy.join("sweep.json").exists());
}

#[test]
fn bad_task_indices_and_foreign_task_directories_are_errors() {
    let d = scratch_dir("tasks");
    let spec = write(&d, "a.toml", SMALL);
    let out = d.join("sweep");
    let plan = plan_sweep(&spec, &out).unwrap();
    let e = run_task(&out, &plan, 4, "--task", &mut Silent).unwrap_err();
    assert!(
        matches!(
            e,
            Error::TaskIndex {
                index: 4,
                tasks: 4,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("0 to 3"), "{e}");
    let e = assignment(&out, 4, Some(9), |_| None).unwrap_err();
    assert!(matches!(e, Error::TaskIndex { index: 9, .. }), "{e}");
    let env = |k: &str| (k == "SLURM_ARRAY_TASK_ID").then(|| "7".to_string());
    assert!(matches!(
        assignment(&out, 4, None, env),
        Err(Error::TaskIndex { index: 7, .. })
    ));
    let env = |k: &str| (k == "SLURM_ARRAY_TASK_ID").then(|| "x".to_string());
    let e = assignment(&out, 4, None, env).unwrap_err().to_string();
    assert!(e.contains("SLURM_ARRAY_TASK_ID"), "{e}");
    let e = assignment(&out, 4, None, |_| None).unwrap_err().to_string();
    assert!(e.contains("--task"), "{e}");
    // Task 1's directory written by a run of another configuration.
    let task = &plan.tasks[1];
    let mut foreign = task.config;
    foreign.contact.mu = 0.9;
    let run_dir = RunDir::new(out.join(&task.dir));
    run_dir.claim(&foreign).unwrap();
    let before = std::fs::read(run_dir.config_path()).unwrap();
    let e = run_task(&out, &plan, 1, "--task", &mut Silent).unwrap_err();
    assert!(matches!(e, Error::ConfigMismatch { .. }), "{e}");
    assert!(e.to_string().contains("mu"), "{e}");
    assert_eq!(std::fs::read(run_dir.config_path()).unwrap(), before);
    assert!(!run_dir.root().join("result.json").exists());
    assert_eq!(
        run_dir.lock_state(),
        LockState::Free,
        "the lock is released"
    );
}

#[test]
fn a_task_held_by_a_live_process_is_not_run_and_a_stale_lock_is_taken_over() {
    let d = scratch_dir("locks");
    let spec = write(&d, "a.toml", SMALL);
    let out = d.join("sweep");
    let plan = plan_sweep(&spec, &out).unwrap();
    let dir = TaskDir::new(&out, &plan.tasks[0]);
    let lock = dir.run_dir().lock().unwrap();
    assert!(matches!(dir.status().unwrap(), TaskStatus::Running(_)));
    // Another lock on the same directory fails (same host, live pid).
    let e = dir.run_dir().lock().unwrap_err();
    assert!(matches!(e, Error::Locked { .. }), "{e}");
    drop(lock);
    assert_eq!(dir.status().unwrap(), TaskStatus::NotStarted);
    // A lock file left by a process that is gone (killed: the kernel
    // released its lock, its name stays).
    let host = softshear::store::host_name();
    let stale =
        format!("{{\"host\":\"{host}\",\"pid\":4294967295,\"since\":0,\"slurm_job\":null}}");
    std::fs::write(dir.run_dir().lock_path(), stale).unwrap();
    assert!(matches!(dir.status().unwrap(), TaskStatus::StaleLock(_)));
    let relock = dir.run_dir().lock().unwrap();
    drop(relock);
    assert_eq!(dir.run_dir().lock_state(), LockState::Free);
}

proptest! {
    /// The ranks of a launcher take disjoint tasks that cover the sweep.
    #[test]
    fn ranks_partition_the_tasks(tasks in 0usize..50, size in 1usize..9) {
        let mut seen = vec![0; tasks];
        for rank in 0..size {
            let env = |k: &str| match k {
                "PMI_RANK" => Some(rank.to_string()),
                "PMI_SIZE" => Some(size.to_string()),
                _ => None,
            };
            let a = assignment(Path::new("d"), tasks, None, env).unwrap();
            prop_assert_eq!(&a.launcher, &format!("pmi rank {rank}/{size}"));
            for t in a.tasks {
                prop_assert_eq!(t % size, rank);
                seen[t] += 1;
            }
        }
        prop_assert!(seen.iter().all(|&c| c == 1));
    }
}

#[test]
fn mpi_ranks_come_before_the_batch_steps_slurm_rank() {
    let env = |k: &str| match k {
        "SLURM_PROCID" => Some("0".to_string()),
        "SLURM_NTASKS" => Some("1".to_string()),
        "OMPI_COMM_WORLD_RANK" => Some("1".to_string()),
        "OMPI_COMM_WORLD_SIZE" => Some("3".to_string()),
        _ => None,
    };
    let a = assignment(Path::new("d"), 7, None, env).unwrap();
    assert_eq!(a.tasks, [1, 4]);
    let bad = |k: &str| match k {
        "SLURM_PROCID" => Some("2".to_string()),
        "SLURM_NTASKS" => Some("2".to_string()),
        _ => None,
    };
    let e = assignment(Path::new("d"), 7, None, bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("SLURM_PROCID=2"), "{e}");
}

fn parse_csv(text: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

#[test]
fn local_sweep_merges_into_seed_to_seed_errors_and_resumes() {
    for protocol in PROTOCOLS {
        local_sweep(protocol);
    }
}

fn local_sweep(protocol: ShearProtocol) {
    let d = scratch_dir(&format!("local-{}", protocol.name()));
    let spec = write(&d, "a.toml", &small_spec(protocol));
    let out = d.join("sweep");
    let plan = plan_sweep(&spec, &out).unwrap();
    assert!(
        plan.tasks
            .iter()
            .all(|t| t.config.shear.protocol == protocol)
    );
    // Half finished: the merge says what is missing.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let first = pool
        .install(|| run_task(&out, &plan, 0, "--task", &mut Silent))
        .unwrap();
    assert!(matches!(first, TaskOutcome::Ran(_)));
    let partial = merge_sweep(&out).unwrap();
    assert_eq!(partial.summary.done, 1);
    assert_eq!(partial.summary.missing, [1, 2, 3]);
    assert_eq!(partial.summary.points[0].seeds_done, 1);
    assert_eq!(partial.summary.points[0].numbers[0].error, None);
    let report = run_local(
        &out,
        LocalOptions {
            jobs: 2,
            threads: 2,
        },
        &|_, _| {},
    )
    .unwrap();
    assert_eq!(report.skipped, [0]);
    assert_eq!(report.ran, [1, 2, 3]);
    assert!(report.failed.is_empty());
    let merged = merge_sweep(&out).unwrap();
    assert_eq!(merged.summary.done, 4);
    assert!(merged.summary.missing.is_empty());
    // points.csv from runs.csv, recomputed here: mean and
    // √(Σ(q − q̄)²/(S(S − 1))) of every number over the seeds of a point.
    let (rh, rows) = parse_csv(&std::fs::read_to_string(out.join("merged/runs.csv")).unwrap());
    let (ph, points) = parse_csv(&std::fs::read_to_string(out.join("merged/points.csv")).unwrap());
    assert_eq!(rows.len(), 4);
    assert_eq!(points.len(), 2);
    assert_eq!(rh[2], "contact.mu");
    for (col, name) in softshear::sweep::RunNumbers::COLUMNS.iter().enumerate() {
        let rc = rh.iter().position(|h| h == name).unwrap();
        let pc = ph.iter().position(|h| h == name).unwrap();
        assert_eq!(ph[pc + 1], format!("{name}_err"));
        for (p, prow) in points.iter().enumerate() {
            let v: Vec<f64> = rows
                .iter()
                .filter(|r| r[1] == p.to_string())
                .map(|r| r[rc].parse().unwrap())
                .collect();
            assert_eq!(v.len(), 2, "{name}");
            let mean: f64 = prow[pc].parse().unwrap();
            let err: f64 = prow[pc + 1].parse().unwrap();
            if v.iter().any(|x| x.is_nan()) {
                continue;
            }
            let m = (v[0] + v[1]) / 2.0;
            let e = (((v[0] - m).powi(2) + (v[1] - m).powi(2)) / 2.0).sqrt();
            assert!(
                (mean - m).abs() <= 1e-12 * m.abs().max(1e-300),
                "{name} {col}: {mean} vs {m}"
            );
            assert!(
                (err - e).abs() <= 1e-9 * e.abs().max(1e-300),
                "{name}: {err} vs {e}"
            );
        }
    }
    // The seeds of one point differ: the errors are not zero (the τ/p fit
    // of these five small simple-shear states is not determined, so that
    // protocol's m is NaN: its pressures tell instead).
    let error = |name: &str| -> f64 {
        points[0][ph.iter().position(|h| h == name).unwrap()]
            .parse()
            .unwrap()
    };
    assert!(error("p_end_err") > 0.0);
    if protocol == ShearProtocol::PureShear {
        assert!(error("m_err") > 0.0);
    }
    // Each task's result is that of a plain run of its configuration.
    let task = &plan.tasks[3];
    let solo = d.join("solo");
    pool.install(|| softshear::run(&task.config, &solo, &mut Silent))
        .unwrap();
    let last = task.config.shear.steps();
    assert_eq!(
        std::fs::read(solo.join(format!("states/state_{last:04}.bin"))).unwrap(),
        std::fs::read(
            out.join(&task.dir)
                .join(format!("states/state_{last:04}.bin"))
        )
        .unwrap()
    );
    assert!(out.join("merged/figures/sweep_contact_mu.svg").exists());
    let loaded = SweepPlan::load(&out).unwrap();
    assert_eq!(loaded, plan);
}

#[test]
fn a_task_that_unjams_is_done_with_the_states_before_it() {
    let d = scratch_dir("unjam");
    // Compressed barely past jamming: pure shear unjams it within a few
    // steps (tests/protocol_knobs.rs checks the run itself).
    let spec = write(
        &d,
        "fragile.toml",
        "seeds = [3]\n\n[base]\npacking.n = 300\ncompression.target_overlap = 1e-4\n\
         shear.gamma_max = 0.02\n\n[[axes]]\nfield = \"contact.mu\"\nvalues = [0.5]\n",
    );
    let out = d.join("sweep");
    let plan = plan_sweep(&spec, &out).unwrap();
    let r = run_task(&out, &plan, 0, "--task", &mut Silent)
        .unwrap()
        .result()
        .clone();
    let total = plan.tasks[0].config.shear.steps() + 1;
    assert!(r.states < total, "{} of {total} states", r.states);
    assert!(r.numbers.jammed_to_gamma < 0.02, "{:?}", r.numbers);
    // Done: a second attempt skips it.
    assert!(matches!(
        run_task(&out, &plan, 0, "--task", &mut Silent).unwrap(),
        softshear::sweep::TaskOutcome::Skipped(_)
    ));
}

/// `shear.protocol` is a field like any other: an axis over the protocols
/// expands into runs of each (the default spelled out in the base), runs
/// and merges, with the protocol in the merged tables; an unknown protocol
/// is named with its place in the spec.
#[test]
fn the_protocol_is_a_field_a_sweep_can_name() {
    let spec = "seeds = [1]\n\n[base]\npacking.n = 200\nshear.gamma_max = 0.002\n\n\
                [[axes]]\nfield = \"shear.protocol\"\nvalues = [\"pure-shear\", \"simple-shear\", \"biaxial\"]\n";
    let e = spec_error(&spec.replace("\"simple-shear\"", "\"triaxial\""));
    assert!(
        e.contains("axes[0].values[1]") && e.contains("triaxial"),
        "{e}"
    );
    let d = scratch_dir("protocol-axis");
    let out = d.join("sweep");
    let plan = plan_sweep(write(&d, "p.toml", spec), &out).unwrap();
    let protocols: Vec<ShearProtocol> =
        plan.tasks.iter().map(|t| t.config.shear.protocol).collect();
    assert_eq!(protocols, PROTOCOLS);
    // The pure-shear task is the plain default run: its configuration (and
    // identity) leave the protocol out.
    let mut plain = RunConfig::default();
    plain.packing.n = 200;
    plain.packing.seed = 1;
    plain.shear.gamma_max = 0.002;
    assert_eq!(plan.tasks[0].config, plain);
    assert!(
        !serde_json::to_string(&plan.tasks[0].config)
            .unwrap()
            .contains("protocol")
    );
    let report = run_local(
        &out,
        LocalOptions {
            jobs: 2,
            threads: 1,
        },
        &|_, _| {},
    )
    .unwrap();
    assert_eq!(report.ran, [0, 1, 2]);
    let merged = merge_sweep(&out).unwrap();
    assert_eq!(merged.summary.done, 3);
    let (header, rows) = parse_csv(&std::fs::read_to_string(out.join("merged/runs.csv")).unwrap());
    let col = header.iter().position(|h| h == "shear.protocol").unwrap();
    let named: Vec<&str> = rows.iter().map(|r| r[col].as_str()).collect();
    assert_eq!(named[..2], ["pure-shear", "simple-shear"]);
    // The biaxial test's value is its table (the merged column holds the
    // configuration's JSON value).
    assert!(named[2].contains("biaxial"), "{}", named[2]);
    for (t, task) in plan.tasks.iter().enumerate() {
        let last = RunDir::new(out.join(&task.dir)).load_state(2).unwrap();
        assert_eq!(last.config.shear.protocol, PROTOCOLS[t]);
    }
}

/// Every sweep and calibration spec the repository ships plans as it is
/// (`examples/sweeps/sensitivity.toml` zips a value that repeats on one
/// axis, which a check for repeated points once refused).
#[test]
fn every_shipped_spec_expands() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    let mut sweeps = 0;
    for entry in std::fs::read_dir(root.join("sweeps")).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            let spec = SweepSpec::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            let points = spec.expand(&p).unwrap_or_else(|e| panic!("{e}"));
            assert!(!points.is_empty(), "{}", p.display());
            sweeps += 1;
        }
    }
    assert!(sweeps >= 8, "{sweeps} sweep specs");
    for entry in std::fs::read_dir(root.join("calibration")).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            softshear::calibrate::CalibrationSpec::load(&p)
                .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        }
    }
}
