//! Running one task of a sweep, and what state each task is in.
//!
//! A task's directory is an ordinary run directory (resumable, locked while
//! it runs) plus two markers written atomically: `result.json` when the
//! task finished (its [`TaskResult`]), `failed.json` when its last attempt
//! failed (the error), removed by the next attempt.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::numbers::RunNumbers;
use super::plan::{SweepPlan, TaskPlan, task_dir};
use crate::analysis::pipeline::AnalysisOptions;
use crate::error::{Error, Result};
use crate::protocol::Observer;
use crate::store::{LockHolder, LockState, RunDir, host_name, write_atomic};

/// What a finished task reports (its `result.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskResult {
    /// Index of the task.
    pub index: usize,
    /// Index of its point.
    pub point: usize,
    /// The packing seed.
    pub seed: u64,
    /// The axis values of its point.
    pub values: Vec<Value>,
    /// The run's numbers.
    pub numbers: RunNumbers,
    /// Stored shear states.
    pub states: usize,
    /// Wall time of the attempt that finished it (simulation and analysis), s.
    pub wall_time_s: f64,
    /// Threads it ran on.
    pub threads: usize,
    /// Host it ran on.
    pub host: String,
    /// Who started it (`--task`, `slurm-array`, `mpi rank 1/2`, `local`, …).
    pub launcher: String,
}

/// Why a task's last attempt failed (its `failed.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskFailure {
    /// The error.
    pub error: String,
    /// Host of the attempt.
    pub host: String,
    /// Who started it.
    pub launcher: String,
}

/// The state of one task.
#[derive(Debug, Clone, PartialEq)]
pub enum TaskStatus {
    /// Nothing written yet.
    NotStarted,
    /// Started, stopped before the end (killed or interrupted), not running:
    /// the next attempt resumes it.
    Interrupted {
        /// Shear states stored so far.
        states: usize,
    },
    /// A live process holds its lock (named once it has written its name).
    Running(Option<LockHolder>),
    /// Its lock file names a process that no longer holds the lock: killed
    /// while running; the next attempt takes the lock and resumes.
    StaleLock(LockHolder),
    /// The last attempt failed.
    Failed(TaskFailure),
    /// Finished (boxed: a result holds every fitted number).
    Done(Box<TaskResult>),
}

impl TaskStatus {
    /// A one-word name: `not-started`, `interrupted`, `running`, `stale`,
    /// `failed`, `done`.
    pub fn name(&self) -> &'static str {
        match self {
            TaskStatus::NotStarted => "not-started",
            TaskStatus::Interrupted { .. } => "interrupted",
            TaskStatus::Running(_) => "running",
            TaskStatus::StaleLock(_) => "stale",
            TaskStatus::Failed(_) => "failed",
            TaskStatus::Done(_) => "done",
        }
    }
}

/// The files of one task.
#[derive(Debug, Clone)]
pub struct TaskDir {
    run: RunDir,
}

impl TaskDir {
    /// The directory of `task` in the sweep directory `sweep_dir`, from its
    /// index ([`task_dir`]), never from a path read from a file.
    pub fn new(sweep_dir: &Path, task: &TaskPlan) -> TaskDir {
        TaskDir {
            run: RunDir::new(sweep_dir.join(task_dir(task.index))),
        }
    }

    /// Its run directory.
    pub fn run_dir(&self) -> &RunDir {
        &self.run
    }

    /// `result.json`.
    pub fn result_path(&self) -> PathBuf {
        self.run.root().join("result.json")
    }

    /// `failed.json`.
    pub fn failure_path(&self) -> PathBuf {
        self.run.root().join("failed.json")
    }

    /// The result, if the task finished.
    pub fn result(&self) -> Result<Option<TaskResult>> {
        read_json(&self.result_path())
    }

    /// The state of the task.
    pub fn status(&self) -> Result<TaskStatus> {
        if let Some(r) = self.result()? {
            return Ok(TaskStatus::Done(Box::new(r)));
        }
        match self.run.lock_state() {
            LockState::Held(h) => return Ok(TaskStatus::Running(h)),
            LockState::Stale(h) => return Ok(TaskStatus::StaleLock(h)),
            LockState::Free => {}
        }
        if let Some(f) = read_json::<TaskFailure>(&self.failure_path())? {
            return Ok(TaskStatus::Failed(f));
        }
        if self.run.config_path().exists() {
            let states = self.run.stored_states()?.len();
            return Ok(TaskStatus::Interrupted { states });
        }
        Ok(TaskStatus::NotStarted)
    }
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Option<T>> {
    match std::fs::read_to_string(path) {
        Ok(text) => serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| Error::Store {
                path: path.to_path_buf(),
                message: format!("unreadable: {e}"),
            }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(Error::io(path, e)),
    }
}

/// What [`run_task`] did.
#[derive(Debug, Clone, PartialEq)]
pub enum TaskOutcome {
    /// The task ran (or resumed) to its end.
    Ran(TaskResult),
    /// It had finished before: nothing was done.
    Skipped(TaskResult),
}

impl TaskOutcome {
    /// The task's result either way.
    pub fn result(&self) -> &TaskResult {
        match self {
            TaskOutcome::Ran(r) | TaskOutcome::Skipped(r) => r,
        }
    }
}

/// Runs (or resumes) task `index` of the sweep planned in `sweep_dir`, on
/// the current rayon pool, then analyses it (tables, figures and report in
/// its directory) and writes its `result.json`. A finished task is skipped;
/// a task directory holding a run of another configuration is an error
/// ([`Error::ConfigMismatch`]), as is a task another live process runs
/// ([`Error::Locked`]). A failure is recorded in `failed.json` and
/// returned.
pub fn run_task(
    sweep_dir: &Path,
    plan: &SweepPlan,
    index: usize,
    launcher: &str,
    obs: &mut dyn Observer,
) -> Result<TaskOutcome> {
    let task = plan.task(sweep_dir, index)?;
    let dir = TaskDir::new(sweep_dir, task);
    let _lock = dir.run.lock()?;
    dir.run.claim(&task.config)?;
    if let Some(r) = dir.result()? {
        return Ok(TaskOutcome::Skipped(r));
    }
    let _ = std::fs::remove_file(dir.failure_path());
    let start = std::time::Instant::now();
    match finish_task(&dir, task, launcher, start, obs) {
        Ok(r) => Ok(TaskOutcome::Ran(r)),
        Err(e) => {
            let failure = TaskFailure {
                error: e.to_string(),
                host: host_name(),
                launcher: launcher.into(),
            };
            let json = serde_json::to_string_pretty(&failure).expect("failure serialises");
            write_atomic(&dir.failure_path(), json.as_bytes())?;
            Err(e)
        }
    }
}

fn finish_task(
    dir: &TaskDir,
    task: &TaskPlan,
    launcher: &str,
    start: std::time::Instant,
    obs: &mut dyn Observer,
) -> Result<TaskResult> {
    let states = crate::protocol::run_locked(&task.config, &dir.run, obs)?;
    let total = task.config.shear.steps() + 1;
    let last = match states {
        0 => None,
        k => Some(dir.run.load_state(k - 1)?),
    };
    let Some(last) = last.filter(|l| crate::protocol::is_complete(&task.config, l)) else {
        return Err(Error::Sweep {
            dir: dir.run.root().to_path_buf(),
            message: format!("stopped after {states} of {total} states"),
        });
    };
    let analysis =
        crate::analysis::pipeline::analyse_run(dir.run.root(), &AnalysisOptions::default())?;
    crate::presentation::results::write_results(dir.run.root(), &analysis)?;
    let result = TaskResult {
        index: task.index,
        point: task.point,
        seed: task.seed,
        values: task.values.clone(),
        numbers: RunNumbers::of(&analysis, &last),
        states,
        wall_time_s: start.elapsed().as_secs_f64(),
        threads: rayon::current_num_threads(),
        host: host_name(),
        launcher: launcher.into(),
    };
    let json = serde_json::to_string_pretty(&result).expect("result serialises");
    write_atomic(&dir.result_path(), json.as_bytes())?;
    Ok(result)
}
