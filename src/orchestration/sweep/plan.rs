//! `sweep.json`: the planned tasks of a sweep directory.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::spec::SweepSpec;
use crate::error::{Error, Result};
use crate::simulation::config::RunConfig;
use crate::store::write_atomic;

/// Version of the `sweep.json` format.
pub const SWEEP_FORMAT: u32 = 1;

/// One task: a run of the sweep in its own directory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskPlan {
    /// Index of the task (its place in the stable task order).
    pub index: usize,
    /// Index of its point (combination of axis values).
    pub point: usize,
    /// The packing seed.
    pub seed: u64,
    /// The value of every axis, in the spec's order.
    pub values: Vec<Value>,
    /// The full configuration.
    pub config: RunConfig,
    /// Its run directory, relative to the sweep directory.
    pub dir: PathBuf,
}

/// The run directory of task `index`, relative to the sweep directory:
/// `tasks/task_NNNN`, from the index alone.
pub fn task_dir(index: usize) -> PathBuf {
    PathBuf::from("tasks").join(format!("task_{index:04}"))
}

/// Every task of a sweep, as planned into `DIR/sweep.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepPlan {
    /// [`SWEEP_FORMAT`] at writing.
    pub format_version: u32,
    /// The spec it was planned from.
    pub spec: SweepSpec,
    /// The tasks, by index.
    pub tasks: Vec<TaskPlan>,
}

impl SweepPlan {
    /// The plan of `spec` (read from `path`, named in errors).
    pub fn new(spec: SweepSpec, path: &Path) -> Result<SweepPlan> {
        let tasks = spec
            .expand(path)?
            .into_iter()
            .enumerate()
            .map(|(index, p)| TaskPlan {
                index,
                point: p.point,
                seed: p.seed,
                values: p.values,
                config: p.config,
                dir: task_dir(index),
            })
            .collect();
        Ok(SweepPlan {
            format_version: SWEEP_FORMAT,
            spec,
            tasks,
        })
    }

    /// Names of the swept fields, in the spec's order.
    pub fn axis_fields(&self) -> Vec<&str> {
        self.spec.axes.iter().map(|a| a.field.as_str()).collect()
    }

    /// Number of points.
    pub fn points(&self) -> usize {
        self.tasks.last().map_or(0, |t| t.point + 1)
    }

    /// Reads `DIR/sweep.json`.
    pub fn load(dir: impl AsRef<Path>) -> Result<SweepPlan> {
        let path = dir.as_ref().join("sweep.json");
        let text = std::fs::read_to_string(&path).map_err(|e| Error::Sweep {
            dir: dir.as_ref().to_path_buf(),
            message: format!("no sweep planned here (reading sweep.json: {e})"),
        })?;
        let plan: SweepPlan = serde_json::from_str(&text).map_err(|e| Error::ConfigFile {
            path: path.clone(),
            message: e.to_string(),
        })?;
        if plan.format_version != SWEEP_FORMAT {
            return Err(Error::Store {
                path,
                message: format!(
                    "sweep format {} is not the supported {SWEEP_FORMAT}",
                    plan.format_version
                ),
            });
        }
        plan.check_task_dirs(&path)?;
        Ok(plan)
    }

    /// Every task must be in its place, in its own directory
    /// ([`task_dir`]): an edited `dir` (into a parent directory, or an absolute path) would
    /// make a task write outside the sweep.
    fn check_task_dirs(&self, path: &Path) -> Result<()> {
        for (k, task) in self.tasks.iter().enumerate() {
            let expected = task_dir(k);
            if task.index != k || task.dir != expected {
                return Err(Error::Store {
                    path: path.to_path_buf(),
                    message: format!(
                        "task {k} is planned as task {} in `{}`, not in `{}`: the plan was \
                         edited; plan the sweep again",
                        task.index,
                        task.dir.display(),
                        expected.display()
                    ),
                });
            }
        }
        Ok(())
    }

    /// Task `index`, or [`Error::TaskIndex`].
    pub fn task(&self, dir: &Path, index: usize) -> Result<&TaskPlan> {
        self.tasks.get(index).ok_or(Error::TaskIndex {
            dir: dir.to_path_buf(),
            index,
            tasks: self.tasks.len(),
        })
    }
}

/// Plans the sweep of the spec file `spec_path` into `out` ([`SweepPlan::write`])
/// and keeps a copy of the spec file as `out/spec.<ext>`.
pub fn plan_sweep(spec_path: impl AsRef<Path>, out: impl AsRef<Path>) -> Result<SweepPlan> {
    let (spec_path, out) = (spec_path.as_ref(), out.as_ref());
    let spec = SweepSpec::load(spec_path)?;
    let plan = SweepPlan::new(spec, spec_path)?;
    if plan.write(out)? {
        let ext = spec_path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("toml");
        let spec_text = std::fs::read(spec_path).map_err(|e| Error::io(spec_path, e))?;
        write_atomic(&out.join(format!("spec.{ext}")), &spec_text)?;
    }
    Ok(plan)
}

impl SweepPlan {
    /// Writes the plan into `out/sweep.json`; returns whether it wrote (false:
    /// `out` already holds this very plan, nothing changes). A directory
    /// that holds another sweep, or other files, is refused and left
    /// untouched.
    pub fn write(&self, out: impl AsRef<Path>) -> Result<bool> {
        let out = out.as_ref();
        let existing = out.join("sweep.json");
        if existing.exists() {
            let old = SweepPlan::load(out)?;
            if old == *self {
                return Ok(false);
            }
            return Err(Error::Sweep {
                dir: out.to_path_buf(),
                message: format!(
                    "holds another sweep ({}); plan into a new directory",
                    plan_difference(&old, self)
                ),
            });
        }
        if let Ok(mut entries) = std::fs::read_dir(out)
            && entries.next().is_some()
        {
            return Err(Error::Sweep {
                dir: out.to_path_buf(),
                message: "is not empty and holds no sweep; plan into a new directory".into(),
            });
        }
        let json = serde_json::to_string_pretty(self).expect("plan serialises");
        write_atomic(&existing, json.as_bytes())?;
        Ok(true)
    }
}

fn plan_difference(old: &SweepPlan, new: &SweepPlan) -> String {
    if old.tasks.len() != new.tasks.len() {
        return format!(
            "{} tasks planned, the spec gives {}",
            old.tasks.len(),
            new.tasks.len()
        );
    }
    if old.spec.axes != new.spec.axes {
        return "other axes".into();
    }
    if old.spec.seeds != new.spec.seeds {
        return "other seeds".into();
    }
    match old.tasks.iter().zip(&new.tasks).find(|(a, b)| a != b) {
        Some((a, _)) => format!("task {} has another configuration", a.index),
        None => "another spec".into(),
    }
}
