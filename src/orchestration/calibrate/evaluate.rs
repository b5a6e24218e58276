//! A calibration directory, its evaluations as ordinary sweeps, and the
//! loop that proposes, runs and records them.
//!
//! ```text
//! DIR/calibration.json            the spec (a resumed calibration must match it)
//! DIR/evaluations/eval_NNNN/      evaluation N: a sweep (sweep.json, tasks/)
//! DIR/calibration.csv             every finished evaluation
//! DIR/best.toml, DIR/best.json    the best point as a ready configuration
//! DIR/figures/                    distance per evaluation, surrogate map
//! ```

use std::path::{Path, PathBuf};

use super::evaluation::{Evaluation, PACKING_COLUMNS, distance};
use super::search::{Observation, propose};
use super::spec::CalibrationSpec;
use crate::analysis::ensemble::MeanError;
use crate::analysis::tables::AnisotropyRow;
use crate::error::{Error, Result};
use crate::orchestration::sweep::{
    LocalOptions, RunNumbers, SbatchOptions, SweepPlan, TaskDir, TaskStatus, run_local, submit,
    write_sbatch,
};
use crate::store::write_atomic;

/// Where an evaluation's tasks run.
#[derive(Debug, Clone, PartialEq)]
pub enum Launcher {
    /// On this machine ([`run_local`]).
    Local(LocalOptions),
    /// As Slurm job arrays, one per evaluation, submitted a round at a time;
    /// the calibration polls the tasks' markers every `poll` seconds.
    Slurm {
        /// The job arrays' options.
        sbatch: SbatchOptions,
        /// Seconds between looks at the tasks.
        poll: f64,
    },
}

/// What [`calibrate`] reports while it runs.
pub enum Progress<'a> {
    /// A round's points are planned and about to run.
    Round {
        /// The evaluations of the round.
        evaluations: std::ops::Range<usize>,
    },
    /// A task (one seed of one evaluation) finished or failed.
    Task {
        /// The evaluation.
        evaluation: usize,
        /// What happened.
        message: String,
    },
    /// An evaluation is complete.
    Evaluated(&'a Evaluation),
}

/// [`PACKING_COLUMNS`] of one finished run: φ from its compressed state,
/// the rest from its analysis's `fig1_anisotropies.csv` (first two rows).
fn packing_of(run: &crate::store::RunDir) -> Result<[f64; 5]> {
    let s0 = run.load_state(0)?;
    let phi = s0.particles.disk_area() / s0.cell.area();
    let path = run.root().join("analysis").join("fig1_anisotropies.csv");
    let bad = |m: String| Error::Calibration {
        dir: path.clone(),
        message: m,
    };
    let mut r = csv::Reader::from_path(&path).map_err(|e| bad(e.to_string()))?;
    let rows: Vec<AnisotropyRow> = r
        .deserialize()
        .take(2)
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| bad(e.to_string()))?;
    let [first, second] = rows.as_slice() else {
        return Err(bad("fewer than two states".into()));
    };
    let slope = (second.stress_ratio - first.stress_ratio) / (second.gamma - first.gamma);
    Ok([
        phi,
        first.z,
        first.z_without_rattlers,
        first.sliding_fraction,
        slope,
    ])
}

/// The directory of evaluation `index`, relative to the calibration's.
pub fn evaluation_dir(index: usize) -> PathBuf {
    PathBuf::from("evaluations").join(format!("eval_{index:04}"))
}

/// Runs (or resumes) the calibration of `spec` in `dir` to its budget and
/// writes its results; returns every evaluation. The sequence of
/// evaluations depends only on the spec and the finished runs, so an
/// interrupted calibration, started again, proposes the same points and
/// finished runs are never recomputed.
pub fn calibrate(
    spec: &CalibrationSpec,
    dir: &Path,
    launcher: &Launcher,
    progress: &(dyn Fn(Progress<'_>) + Sync),
) -> Result<Vec<Evaluation>> {
    claim(spec, dir)?;
    let mut done: Vec<Evaluation> = Vec::new();
    while done.len() < spec.budget {
        let first = done.len();
        let count = spec.batch.min(spec.budget - first);
        let obs: Vec<Observation> = done.iter().map(Evaluation::observation).collect();
        let points = propose(spec, &obs, first, count);
        let dirs: Vec<PathBuf> = (first..first + count)
            .map(|i| dir.join(evaluation_dir(i)))
            .collect();
        for (p, d) in points.iter().zip(&dirs) {
            let plan = SweepPlan::new(
                spec.round_sweep(std::slice::from_ref(p)),
                &dir.join("calibration.json"),
            )?;
            plan.write(d).map_err(|e| Error::Calibration {
                dir: dir.to_path_buf(),
                message: format!(
                    "evaluation {} cannot be planned ({e}): the calibration's history \
                     changed (another build or edited results); calibrate into a new directory",
                    d.display()
                ),
            })?;
        }
        progress(Progress::Round {
            evaluations: first..first + count,
        });
        run_round(&dirs, first, launcher, progress)?;
        for (k, (p, d)) in points.iter().zip(&dirs).enumerate() {
            let e = collect(spec, first + k, p, d)?;
            progress(Progress::Evaluated(&e));
            done.push(e);
        }
        super::output::write_table(spec, dir, &done)?;
    }
    super::output::write_results(spec, dir, &done)?;
    Ok(done)
}

/// Writes `DIR/calibration.json`, or checks that the one there is `spec`
/// up to its budget: a calibration continues with a larger (or smaller)
/// budget as long as its initial design stays the same, since the
/// sequence of evaluations does not depend on the budget otherwise.
fn claim(spec: &CalibrationSpec, dir: &Path) -> Result<()> {
    let path = dir.join("calibration.json");
    let json = serde_json::to_string_pretty(spec).expect("spec serialises");
    match std::fs::read_to_string(&path) {
        Ok(old) if old == json => Ok(()),
        Ok(old) => {
            let same_but_budget = serde_json::from_str::<CalibrationSpec>(&old)
                .ok()
                .filter(|o| {
                    o.initial_design() == spec.initial_design()
                        && CalibrationSpec {
                            budget: spec.budget,
                            ..o.clone()
                        } == *spec
                });
            match same_but_budget {
                Some(_) => write_atomic(&path, json.as_bytes()),
                None => Err(Error::Calibration {
                    dir: dir.to_path_buf(),
                    message: "holds a calibration of another spec (only the budget may change); \
                              calibrate into a new directory"
                        .into(),
                }),
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            if let Ok(mut entries) = std::fs::read_dir(dir)
                && entries.next().is_some()
            {
                return Err(Error::Calibration {
                    dir: dir.to_path_buf(),
                    message: "is not empty and holds no calibration; use a new directory".into(),
                });
            }
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
            write_atomic(&path, json.as_bytes())
        }
        Err(e) => Err(Error::io(&path, e)),
    }
}

/// Runs every unfinished task of a round's evaluations.
fn run_round(
    dirs: &[PathBuf],
    first: usize,
    launcher: &Launcher,
    progress: &(dyn Fn(Progress<'_>) + Sync),
) -> Result<()> {
    match launcher {
        Launcher::Local(opt) => {
            for (k, d) in dirs.iter().enumerate() {
                let report = run_local(d, *opt, &|i, out| {
                    let message = match out {
                        Ok(crate::orchestration::sweep::TaskOutcome::Ran(r)) => {
                            format!("seed {}: done in {:.1} s", r.seed, r.wall_time_s)
                        }
                        Ok(crate::orchestration::sweep::TaskOutcome::Skipped(r)) => {
                            format!("seed {}: finished before", r.seed)
                        }
                        Err(e) => format!("task {i}: {e}"),
                    };
                    progress(Progress::Task {
                        evaluation: first + k,
                        message,
                    });
                })?;
                if !report.left_to_others.is_empty() {
                    return Err(Error::Calibration {
                        dir: d.clone(),
                        message: "another process runs some of its tasks: wait for it, then \
                                  calibrate again"
                            .into(),
                    });
                }
            }
            Ok(())
        }
        Launcher::Slurm { sbatch, poll } => {
            for d in dirs {
                let (script, tasks) = write_sbatch(
                    d,
                    &SbatchOptions {
                        unfinished_only: true,
                        ..sbatch.clone()
                    },
                )?;
                if !tasks.is_empty() {
                    submit(&script)?;
                }
            }
            loop {
                let mut waiting = 0;
                for d in dirs {
                    let plan = SweepPlan::load(d)?;
                    for t in &plan.tasks {
                        match TaskDir::new(d, t).status()? {
                            TaskStatus::Done(_) | TaskStatus::Failed(_) => {}
                            _ => waiting += 1,
                        }
                    }
                }
                if waiting == 0 {
                    return Ok(());
                }
                std::thread::sleep(std::time::Duration::from_secs_f64(poll.max(0.1)));
            }
        }
    }
}

/// The evaluation of the sweep in `d`: its finished seeds pooled. An
/// evaluation with a failed seed is an error naming the task (the
/// calibration stops rather than learn from a partial ensemble).
fn collect(spec: &CalibrationSpec, index: usize, x: &[f64], d: &Path) -> Result<Evaluation> {
    let plan = SweepPlan::load(d)?;
    let mut runs = Vec::new();
    let mut packings = Vec::new();
    let mut task_time_s = 0.0;
    for t in &plan.tasks {
        let task = TaskDir::new(d, t);
        match task.status()? {
            TaskStatus::Done(r) => {
                task_time_s += r.wall_time_s;
                runs.push(r.numbers.values());
                packings.push(packing_of(task.run_dir())?);
            }
            other => {
                return Err(Error::Calibration {
                    dir: d.to_path_buf(),
                    message: format!(
                        "task {} (seed {}) is {}: see its failed.json or logs, then calibrate \
                         again",
                        t.index,
                        t.seed,
                        other.name()
                    ),
                });
            }
        }
    }
    let quantities: Vec<MeanError> = (0..RunNumbers::COLUMNS.len())
        .map(|k| MeanError::of(&runs.iter().map(|v| v[k]).collect::<Vec<_>>()))
        .collect();
    let packing = (0..PACKING_COLUMNS.len())
        .map(|k| MeanError::of(&packings.iter().map(|v| v[k]).collect::<Vec<_>>()))
        .collect();
    let (distance, distance_err) = distance(spec, &quantities);
    Ok(Evaluation {
        index,
        x: x.to_vec(),
        values: spec.knobs.iter().zip(x).map(|(k, &u)| k.value(u)).collect(),
        quantities,
        distance,
        distance_err,
        packing,
        seeds: runs.len(),
        task_time_s,
    })
}
