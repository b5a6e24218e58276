//! Sweeps on real launchers: a Slurm job array (against a running cluster,
//! e.g. the one-node cluster `.ci/run` starts) and `mpirun -np 2`.
//!
//! These tests need services. Without `SLURM_CONF` (and `sbatch`), or
//! without `mpirun`, they print why they are skipped and pass; `.ci/run`
//! provides both.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use softshear::sweep::{SweepPlan, TaskDir, TaskStatus};
use test_support::scratch_dir;

/// 4 tasks: 2 values of μ × 2 seeds, 300 disks, γ ≤ 0.002.
const SPEC: &str = "seeds = [1, 2]\n\n[base]\npacking.n = 300\nshear.gamma_max = 0.002\n\n\
                    [[axes]]\nfield = \"contact.mu\"\nvalues = [0.3, 0.5]\n";

fn exe() -> Command {
    Command::new(env!("CARGO_BIN_EXE_softshear"))
}

fn on_path(program: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|paths| std::env::split_paths(&paths).any(|d| d.join(program).is_file()))
}

fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{cmd:?}: {}\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn plan(dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let spec = dir.join("spec.toml");
    std::fs::write(&spec, SPEC).unwrap();
    let sweep = dir.join("sweep");
    run_ok(
        exe()
            .args(["sweep", "plan"])
            .arg(&spec)
            .arg("--out")
            .arg(&sweep),
    );
    sweep
}

/// `runs.csv` without its wall-time column (the only one that is not a
/// function of the configurations).
fn runs_without_wall_time(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("merged/runs.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let wall = header.iter().position(|h| *h == "wall_time_s").unwrap();
    text.lines()
        .map(|l| {
            let mut cells: Vec<&str> = l.split(',').collect();
            cells.remove(wall);
            cells.join(",")
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn all_done(dir: &Path) -> bool {
    let plan = SweepPlan::load(dir).unwrap();
    plan.tasks
        .iter()
        .all(|t| matches!(TaskDir::new(dir, t).status(), Ok(TaskStatus::Done(_))))
}

#[test]
fn slurm_job_array_merges_to_the_local_sweep_bit_for_bit() {
    if std::env::var_os("SLURM_CONF").is_none() || !on_path("sbatch") {
        test_support::outside_tool_missing(
            "no Slurm cluster (SLURM_CONF unset or sbatch not on PATH); \
             `.ci/run` starts a one-node cluster for this test",
        );
        return;
    }
    let d = scratch_dir("slurm");
    let cluster = plan(&d.join("cluster"));
    let out = run_ok(
        exe()
            .args(["sweep", "slurm"])
            .arg(&cluster)
            .args([
                "--max-parallel",
                "2",
                "--cpus-per-task",
                "1",
                "--time",
                "00:10:00",
            ])
            .arg("--submit"),
    );
    let job = out
        .lines()
        .find_map(|l| l.strip_prefix("submitted job "))
        .unwrap_or_else(|| panic!("no job id in {out}"))
        .trim()
        .to_string();
    // Wait for the array to leave the queue.
    let start = Instant::now();
    loop {
        let q = run_ok(Command::new("squeue").args(["-h", "-j", &job, "-o", "%i %T"]));
        if q.trim().is_empty() {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(600),
            "job {job} still queued after 10 min:\n{q}"
        );
        std::thread::sleep(Duration::from_millis(500));
    }
    let logs: Vec<_> = std::fs::read_dir(cluster.join("logs")).unwrap().collect();
    assert_eq!(logs.len(), 4, "one log per array task");
    assert!(all_done(&cluster), "every task finished under Slurm");
    let plan = SweepPlan::load(&cluster).unwrap();
    for t in &plan.tasks {
        let r = TaskDir::new(&cluster, t).result().unwrap().unwrap();
        assert!(r.launcher.starts_with("slurm-array"), "{}", r.launcher);
        assert_eq!(r.threads, 1);
    }
    run_ok(exe().args(["sweep", "merge"]).arg(&cluster));
    let local = plan_and_run_locally(&d.join("local"));
    assert_eq!(
        runs_without_wall_time(&cluster),
        runs_without_wall_time(&local)
    );
    for f in ["points.csv", "summary.json"] {
        assert_eq!(
            std::fs::read(cluster.join("merged").join(f)).unwrap(),
            std::fs::read(local.join("merged").join(f)).unwrap(),
            "{f}"
        );
    }
}

fn plan_and_run_locally(dir: &Path) -> PathBuf {
    let sweep = plan(dir);
    run_ok(
        exe()
            .args(["sweep", "local"])
            .arg(&sweep)
            .args(["-j", "1", "--threads", "2"]),
    );
    run_ok(exe().args(["sweep", "merge"]).arg(&sweep));
    sweep
}

#[test]
fn mpirun_ranks_take_disjoint_tasks_covering_the_sweep() {
    if !on_path("mpirun") {
        test_support::outside_tool_missing(
            "mpirun not on PATH (Debian: apt-get install openmpi-bin; `.ci/run` installs it)",
        );
        return;
    }
    let d = scratch_dir("mpi");
    let sweep = plan(&d);
    run_ok(
        Command::new("mpirun")
            .args(["-np", "2", "--oversubscribe"])
            // Open MPI refuses root without these (CI containers run as root).
            .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
            .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
            .arg(env!("CARGO_BIN_EXE_softshear"))
            .args(["sweep", "run"])
            .arg(&sweep)
            .args(["--threads", "1"]),
    );
    let plan = SweepPlan::load(&sweep).unwrap();
    assert_eq!(plan.tasks.len(), 4);
    for t in &plan.tasks {
        let r = TaskDir::new(&sweep, t)
            .result()
            .unwrap()
            .unwrap_or_else(|| panic!("task {} not run", t.index));
        assert_eq!(r.launcher, format!("mpi rank {}/2", t.index % 2));
    }
}

#[test]
fn a_sweep_directory_with_spaces_and_shell_characters_gives_a_working_job_array() {
    if std::env::var_os("SLURM_CONF").is_none() || !on_path("sbatch") {
        test_support::outside_tool_missing(
            "no Slurm cluster (SLURM_CONF unset or sbatch not on PATH); \
             `.ci/run` starts a one-node cluster for this test",
        );
        return;
    }
    let d = scratch_dir("odd-names");
    let odd = d.join("my sweep $HOME;`id` 'q' \"dq\" #1 %a & (x)");
    std::fs::create_dir_all(&odd).unwrap();
    let spec = odd.join("spec.toml");
    std::fs::write(
        &spec,
        "seeds = [1, 2]\n[base]\npacking.n = 200\nshear.gamma_max = 0.001\n",
    )
    .unwrap();
    let sweep = odd.join("sweep #2 %j");
    run_ok(
        exe()
            .args(["sweep", "plan"])
            .arg(&spec)
            .arg("--out")
            .arg(&sweep),
    );
    let out = run_ok(exe().args(["sweep", "slurm"]).arg(&sweep).args([
        "--cpus-per-task",
        "1",
        "--time",
        "00:10:00",
        "--submit",
    ]));
    let job = out
        .lines()
        .find_map(|l| l.strip_prefix("submitted job "))
        .unwrap_or_else(|| panic!("no job id in {out}"))
        .trim()
        .to_string();
    let start = Instant::now();
    while !run_ok(Command::new("squeue").args(["-h", "-j", &job, "-o", "%i"]))
        .trim()
        .is_empty()
    {
        assert!(
            start.elapsed() < Duration::from_secs(600),
            "job {job} still queued"
        );
        std::thread::sleep(Duration::from_millis(500));
    }
    let mut logs: Vec<String> = std::fs::read_dir(sweep.join("logs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    logs.sort();
    assert_eq!(
        logs,
        ["task_0.log", "task_1.log"],
        "the logs in the sweep's logs/"
    );
    assert!(all_done(&sweep), "every task finished under Slurm");
    let names = run_ok(Command::new("scontrol").args(["show", "job", &job]));
    assert!(names.contains("JobName=softshear-sweep #2 %j"), "{names}");
}
