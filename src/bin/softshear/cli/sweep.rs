//! `softshear sweep …`: plan, run, schedule, inspect and merge sweeps.

use std::path::PathBuf;

use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};

use super::progress::Bars;
use softshear::sweep::{
    LocalOptions, SbatchOptions, SweepPlan, TaskDir, TaskOutcome, TaskStatus, assignment,
    merge_sweep, plan_sweep, run_local, run_task, submit, threads_per_job, value_text,
    write_sbatch,
};

type CliResult = Result<(), Box<dyn std::error::Error>>;

/// The sweep subcommands.
#[derive(Debug, Clone, Subcommand)]
pub enum SweepCommand {
    /// Expand a sweep spec (TOML or JSON) into DIR/sweep.json: every task
    /// with its index, full configuration and run directory.
    Plan {
        /// The spec: `base` (a partial configuration), `axes` (field and
        /// values), `seeds`, `mode` (grid or zip).
        spec: PathBuf,
        /// The sweep directory (new, empty, or planned from the same spec).
        #[arg(long)]
        out: PathBuf,
    },
    /// Run (or resume) tasks: task I with --task; else the task of
    /// SLURM_ARRAY_TASK_ID; else, under `srun -n` / `mpirun -np`, tasks
    /// rank, rank + size, …. Finished tasks are skipped.
    Run {
        /// The sweep directory.
        dir: PathBuf,
        /// Task index.
        #[arg(long)]
        task: Option<usize>,
        /// Worker threads (0 = all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Run every unfinished task on this machine, K at a time.
    Local {
        /// The sweep directory.
        dir: PathBuf,
        /// Tasks at a time.
        #[arg(short = 'j', long, default_value_t = 1)]
        jobs: usize,
        /// Threads in all, split between the tasks (0 = all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Write DIR/sweep.sbatch, a Slurm job array over the tasks (one log per
    /// task in DIR/logs), and with --submit submit it.
    Slurm(SlurmArgs),
    /// Each task's state (not started, interrupted, running, stale lock,
    /// failed with its error, done) and the counts.
    Status {
        /// The sweep directory.
        dir: PathBuf,
    },
    /// Pool the finished tasks into DIR/merged (runs.csv, points.csv,
    /// summary.json, one figure per axis); says what is missing.
    Merge {
        /// The sweep directory.
        dir: PathBuf,
    },
}

/// Options of `sweep slurm`.
#[derive(Debug, Clone, Args)]
pub struct SlurmArgs {
    /// The sweep directory.
    pub dir: PathBuf,
    /// The job array's resources and setup.
    #[command(flatten)]
    pub sbatch: SbatchArgs,
    /// Only the tasks not yet done (resubmitting after failures or time-outs).
    #[arg(long)]
    pub unfinished: bool,
    /// Submit with sbatch and print the job id.
    #[arg(long)]
    pub submit: bool,
}

/// What a Slurm job array asks for (`sweep slurm`, `calibrate --slurm`).
#[derive(Debug, Clone, Args)]
pub struct SbatchArgs {
    /// At most M array tasks at once (`--array=…%M`) [default: no limit].
    #[arg(long, value_name = "M")]
    pub max_parallel: Option<usize>,
    /// Time limit per task, as sbatch takes it (e.g. 02:00:00) [default: the partition's].
    #[arg(long)]
    pub time: Option<String>,
    /// CPUs (threads) per task.
    #[arg(long, default_value_t = 2)]
    pub cpus_per_task: usize,
    /// Memory per task (e.g. 2G) [default: the partition's].
    #[arg(long)]
    pub mem: Option<String>,
    /// Partition [default: the cluster's default].
    #[arg(long)]
    pub partition: Option<String>,
    /// Account [default: the user's default].
    #[arg(long)]
    pub account: Option<String>,
    /// A line run before each task (e.g. "module load gcc"); repeatable.
    #[arg(long, value_name = "LINE")]
    pub setup: Vec<String>,
    /// The softshear executable the jobs run [default: this one].
    #[arg(long)]
    pub exe: Option<PathBuf>,
}

impl SbatchArgs {
    /// The job array's options (`unfinished_only`: only the tasks not yet
    /// done).
    pub fn options(&self, unfinished_only: bool) -> std::io::Result<SbatchOptions> {
        let exe = match &self.exe {
            Some(p) => std::path::absolute(p)?,
            None => std::env::current_exe()?,
        };
        Ok(SbatchOptions {
            exe,
            max_parallel: self.max_parallel,
            time: self.time.clone(),
            cpus_per_task: self.cpus_per_task.max(1),
            mem: self.mem.clone(),
            partition: self.partition.clone(),
            account: self.account.clone(),
            unfinished_only,
            setup: self.setup.clone(),
        })
    }
}

/// Runs a sweep subcommand.
pub fn execute(cmd: &SweepCommand) -> CliResult {
    match cmd {
        SweepCommand::Plan { spec, out } => {
            let plan = plan_sweep(spec, out)?;
            let order = match plan.spec.mode {
                softshear::sweep::Combine::Grid => "axes as nested loops",
                softshear::sweep::Combine::Zip => "the axes' k-th values form point k",
            };
            say!(
                "{}: {} tasks ({} points × {} seeds), task order: {order}, seeds innermost",
                out.join("sweep.json").display(),
                plan.tasks.len(),
                plan.points(),
                plan.spec.seeds.len()
            );
            Ok(())
        }
        SweepCommand::Run { dir, task, threads } => run(dir, *task, *threads),
        SweepCommand::Local { dir, jobs, threads } => local(dir, *jobs, *threads),
        SweepCommand::Slurm(a) => slurm(a),
        SweepCommand::Status { dir } => status(dir),
        SweepCommand::Merge { dir } => {
            let m = merge_sweep(dir)?;
            let s = &m.summary;
            say!(
                "merged {} of {} tasks into {}",
                s.done,
                s.tasks,
                dir.join("merged").display()
            );
            if !s.missing.is_empty() {
                say!(
                    "missing tasks: {} (failed: {})",
                    softshear::sweep::array_ranges(&s.missing),
                    if s.failed.is_empty() {
                        "none".into()
                    } else {
                        softshear::sweep::array_ranges(&s.failed)
                    }
                );
            }
            Ok(())
        }
    }
}

fn run(dir: &std::path::Path, task: Option<usize>, threads: usize) -> CliResult {
    let plan = SweepPlan::load(dir)?;
    let a = assignment(dir, plan.tasks.len(), task, |k| std::env::var(k).ok())?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let (mut failed, mut others) = (Vec::new(), Vec::new());
    for &i in &a.tasks {
        let t = &plan.tasks[i];
        say!(
            "task {i} ({}), seed {}: {}",
            a.launcher,
            t.seed,
            describe(&plan, i)
        );
        let mut bars = Bars::default();
        let out = pool.install(|| run_task(dir, &plan, i, &a.launcher, &mut bars));
        bars.finish();
        match out {
            Ok(TaskOutcome::Skipped(_)) => say!("task {i}: finished before, skipped"),
            Ok(TaskOutcome::Ran(r)) => say!(
                "task {i}: done in {:.1} s, τ/p = {:.4} tanh(γ/{:.5})",
                r.wall_time_s,
                r.numbers.fits.m,
                r.numbers.fits.gamma0
            ),
            Err(softshear::Error::Locked { holder, .. }) => {
                say!("task {i}: left to {holder}, which runs it");
                others.push(i);
            }
            Err(e) => {
                eprintln!("task {i}: error: {e}");
                failed.push(i);
            }
        }
    }
    if !others.is_empty() {
        say!("{}", left_to_others(&others).trim_start_matches("; "));
    }
    if failed.is_empty() {
        Ok(())
    } else {
        Err(format!("tasks failed: {}", softshear::sweep::array_ranges(&failed)).into())
    }
}

/// `; N left to another process (tasks …)`, or nothing for none: a task
/// another live process holds is its work, not a failure.
fn left_to_others(tasks: &[usize]) -> String {
    if tasks.is_empty() {
        return String::new();
    }
    format!(
        "; {} left to another process that runs them (tasks {})",
        tasks.len(),
        softshear::sweep::array_ranges(tasks)
    )
}

fn describe(plan: &SweepPlan, i: usize) -> String {
    let t = &plan.tasks[i];
    let v: Vec<String> = plan
        .axis_fields()
        .iter()
        .zip(&t.values)
        .map(|(f, v)| format!("{f} = {}", value_text(v)))
        .collect();
    if v.is_empty() {
        "base configuration".into()
    } else {
        v.join(", ")
    }
}

fn local(dir: &std::path::Path, jobs: usize, threads: usize) -> CliResult {
    let plan = SweepPlan::load(dir)?;
    let jobs = jobs.max(1);
    say!(
        "{} tasks, {jobs} at a time, {} threads each",
        plan.tasks.len(),
        threads_per_job(threads, jobs.min(plan.tasks.len().max(1)))
    );
    let bar = ProgressBar::new(plan.tasks.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "sweep [{elapsed_precise}] {bar:30} {pos}/{len} tasks, ETA {eta}",
        )
        .expect("template"),
    );
    let start = std::time::Instant::now();
    let report = run_local(dir, LocalOptions { jobs, threads }, &|i, out| {
        let line = match out {
            Ok(TaskOutcome::Ran(r)) => format!(
                "task {i} ({}): done in {:.1} s",
                describe(&plan, i),
                r.wall_time_s
            ),
            Ok(TaskOutcome::Skipped(_)) => format!("task {i}: finished before, skipped"),
            Err(softshear::Error::Locked { holder, .. }) => {
                format!("task {i}: left to {holder}, which runs it")
            }
            Err(e) => format!("task {i}: error: {e}"),
        };
        if bar.is_hidden() {
            say!("{line}");
        } else {
            bar.println(line);
        }
        bar.inc(1);
    })?;
    bar.finish();
    say!(
        "{} ran, {} skipped, {} failed in {:.1} s{}",
        report.ran.len(),
        report.skipped.len(),
        report.failed.len(),
        start.elapsed().as_secs_f64(),
        left_to_others(&report.left_to_others)
    );
    if report.failed.is_empty() {
        Ok(())
    } else {
        let idx: Vec<usize> = report.failed.iter().map(|f| f.0).collect();
        Err(format!("tasks failed: {}", softshear::sweep::array_ranges(&idx)).into())
    }
}

fn slurm(a: &SlurmArgs) -> CliResult {
    let opt = a.sbatch.options(a.unfinished)?;
    let (script, tasks) = write_sbatch(&a.dir, &opt)?;
    if tasks.is_empty() {
        say!("every task is done: nothing to submit");
        return Ok(());
    }
    say!(
        "{}: job array over tasks {}",
        script.display(),
        softshear::sweep::array_ranges(&tasks)
    );
    if a.submit {
        let id = submit(&script)?;
        say!("submitted job {id}");
    }
    Ok(())
}

fn status(dir: &std::path::Path) -> CliResult {
    let plan = SweepPlan::load(dir)?;
    let mut counts = std::collections::BTreeMap::new();
    for t in &plan.tasks {
        let st = TaskDir::new(dir, t).status()?;
        let detail = match &st {
            TaskStatus::NotStarted => String::new(),
            TaskStatus::Interrupted { states } => format!("{states} states stored"),
            TaskStatus::Running(Some(h)) => format!("{h}"),
            TaskStatus::Running(None) => "starting".into(),
            TaskStatus::StaleLock(h) => format!("stale lock: {h} is gone; resumes on the next run"),
            TaskStatus::Failed(f) => format!("{} (on {}, {})", f.error, f.host, f.launcher),
            TaskStatus::Done(r) => {
                format!("{} states, {:.1} s on {}", r.states, r.wall_time_s, r.host)
            }
        };
        say!(
            "task {:4}  {:11}  {}  {detail}",
            t.index,
            st.name(),
            describe(&plan, t.index)
        );
        *counts.entry(st.name()).or_insert(0usize) += 1;
    }
    let parts: Vec<String> = counts.iter().map(|(k, v)| format!("{v} {k}")).collect();
    say!("{} tasks: {}", plan.tasks.len(), parts.join(", "));
    Ok(())
}
