//! Every task of a sweep on this machine, several at a time.

use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use super::plan::SweepPlan;
use super::task::{TaskOutcome, run_task};
use crate::error::{Error, Result};
use crate::protocol::Silent;

/// How `sweep local` shares the machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LocalOptions {
    /// Tasks at a time (at least 1).
    pub jobs: usize,
    /// Threads in all (0: every core), split evenly between the tasks
    /// running at once (at least one each). Results do not depend on it.
    pub threads: usize,
}

/// What `sweep local` did, by task index (ascending).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LocalReport {
    /// Tasks that ran (or resumed) to their end.
    pub ran: Vec<usize>,
    /// Tasks finished before.
    pub skipped: Vec<usize>,
    /// Tasks another live process was running (its lock held): left to
    /// it, not failed.
    pub left_to_others: Vec<usize>,
    /// Tasks that failed, with the error.
    pub failed: Vec<(usize, String)>,
}

/// Threads per task when `threads` (0: all cores) are shared by `jobs`.
pub fn threads_per_job(threads: usize, jobs: usize) -> usize {
    let total = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    (total / jobs.max(1)).max(1)
}

/// Runs every task of the sweep in `dir` that has not finished, `jobs` at a
/// time in task order, each on its own pool; `done` is called after each
/// task (from the worker that ran it). A failing task does not stop the
/// others; it is listed in the report (and its `failed.json`). A task
/// another process is running (a second `sweep local` on the same plan)
/// is left to it: listed apart, not a failure.
pub fn run_local(
    dir: &Path,
    opt: LocalOptions,
    done: &(dyn Fn(usize, &Result<TaskOutcome>) + Sync),
) -> Result<LocalReport> {
    let plan = SweepPlan::load(dir)?;
    let jobs = opt.jobs.max(1).min(plan.tasks.len().max(1));
    let per_job = threads_per_job(opt.threads, jobs);
    let next = AtomicUsize::new(0);
    let report = Mutex::new(LocalReport::default());
    let launcher = format!("local -j {jobs}");
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                let pool = match rayon::ThreadPoolBuilder::new().num_threads(per_job).build() {
                    Ok(p) => p,
                    Err(e) => {
                        report
                            .lock()
                            .expect("report")
                            .failed
                            .push((usize::MAX, e.to_string()));
                        return;
                    }
                };
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= plan.tasks.len() {
                        break;
                    }
                    let out = pool.install(|| run_task(dir, &plan, i, &launcher, &mut Silent));
                    done(i, &out);
                    let mut r = report.lock().expect("report");
                    match out {
                        Ok(TaskOutcome::Ran(_)) => r.ran.push(i),
                        Ok(TaskOutcome::Skipped(_)) => r.skipped.push(i),
                        Err(Error::Locked { .. }) => r.left_to_others.push(i),
                        Err(e) => r.failed.push((i, e.to_string())),
                    }
                }
            });
        }
    });
    let mut r = report.into_inner().expect("report");
    r.ran.sort_unstable();
    r.skipped.sort_unstable();
    r.left_to_others.sort_unstable();
    r.failed.sort_unstable();
    Ok(r)
}
