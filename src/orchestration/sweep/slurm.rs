//! Slurm job arrays over the tasks of a sweep.

use std::path::{Path, PathBuf};

use super::plan::SweepPlan;
use super::task::{TaskDir, TaskStatus};
use crate::error::{Error, Result};
use crate::store::write_atomic;

/// What goes into `sweep.sbatch`.
#[derive(Debug, Clone, PartialEq)]
pub struct SbatchOptions {
    /// The `softshear` executable the tasks run (on a cluster: a path on
    /// the shared filesystem).
    pub exe: PathBuf,
    /// At most this many array tasks at once (`--array=…%M`).
    pub max_parallel: Option<usize>,
    /// Time limit per task (`--time`, e.g. `02:00:00`).
    pub time: Option<String>,
    /// CPUs per task (`--cpus-per-task`); the run uses that many threads.
    pub cpus_per_task: usize,
    /// Memory per task (`--mem`, e.g. `2G`).
    pub mem: Option<String>,
    /// Partition (`--partition`).
    pub partition: Option<String>,
    /// Account (`--account`).
    pub account: Option<String>,
    /// Only the tasks not yet done (to resubmit after failures).
    pub unfinished_only: bool,
    /// Lines put before the command (e.g. `module load …`).
    pub setup: Vec<String>,
}

/// Compresses ascending indices into Slurm's `--array` syntax: `0-3,7,9-10`.
///
/// ```
/// assert_eq!(softshear::sweep::array_ranges(&[0, 1, 2, 3, 7, 9, 10]), "0-3,7,9-10");
/// ```
pub fn array_ranges(indices: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut k = 0;
    while k < indices.len() {
        let start = indices[k];
        let mut end = start;
        while k + 1 < indices.len() && indices[k + 1] == end + 1 {
            k += 1;
            end = indices[k];
        }
        parts.push(if end == start {
            start.to_string()
        } else {
            format!("{start}-{end}")
        });
        k += 1;
    }
    parts.join(",")
}

/// Single-quotes `s` for the shell.
fn quoted(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// Double-quotes `s` as the value of an `#SBATCH` option: sbatch reads
/// those lines itself, not through a shell, and splits them at blanks
/// outside quotes (a `"` inside is escaped by a backslash).
fn sbatch_quoted(s: &str) -> String {
    format!("\"{}\"", s.replace('"', "\\\""))
}

/// Why sbatch cannot be given `dir` in an `#SBATCH` line (`None`: it can):
/// a line break ends the line, and a backslash turns off the `%a` of the
/// log name.
fn unusable_in_sbatch(dir: &str) -> Option<&'static str> {
    if dir.contains(['\n', '\r']) {
        Some("a line break")
    } else if dir.contains('\\') {
        Some("a backslash")
    } else {
        None
    }
}

/// The batch script of the sweep in `dir` (an absolute path, as the job
/// starts elsewhere) over `tasks`: one array task per sweep task, each
/// running `softshear sweep run DIR` (which takes its index from
/// `SLURM_ARRAY_TASK_ID`) with one log per task in `DIR/logs/`. Paths are
/// quoted, so spaces and shell characters in them are taken literally.
pub fn sbatch_script(dir: &Path, tasks: &[usize], opt: &SbatchOptions) -> String {
    let name = dir
        .file_name()
        .map_or("sweep".into(), |n| n.to_string_lossy().into_owned());
    let mut array = array_ranges(tasks);
    if let Some(m) = opt.max_parallel {
        array.push_str(&format!("%{m}"));
    }
    let dir_text = dir.display().to_string();
    let mut s = String::from("#!/bin/bash\n");
    s.push_str("# Written by `softshear sweep slurm`: one array task per sweep task.\n");
    s.push_str(&format!(
        "#SBATCH --job-name={}\n",
        sbatch_quoted(&format!("softshear-{name}"))
    ));
    s.push_str(&format!("#SBATCH --array={array}\n"));
    s.push_str("#SBATCH --ntasks=1\n");
    s.push_str(&format!("#SBATCH --cpus-per-task={}\n", opt.cpus_per_task));
    for (flag, v) in [
        ("time", &opt.time),
        ("mem", &opt.mem),
        ("partition", &opt.partition),
        ("account", &opt.account),
    ] {
        if let Some(v) = v {
            s.push_str(&format!("#SBATCH --{flag}={v}\n"));
        }
    }
    // `%%` is a literal `%` in Slurm's file name patterns.
    let log = format!("{}/logs/task_%a.log", dir_text.replace('%', "%%"));
    s.push_str(&format!("#SBATCH --output={}\n", sbatch_quoted(&log)));
    s.push_str("#SBATCH --open-mode=append\n");
    s.push_str("set -euo pipefail\n");
    for line in &opt.setup {
        s.push_str(line);
        s.push('\n');
    }
    s.push_str(&format!(
        "exec {} sweep run {} --threads \"${{SLURM_CPUS_PER_TASK:-{}}}\"\n",
        quoted(&opt.exe.display().to_string()),
        quoted(&dir_text),
        opt.cpus_per_task
    ));
    s
}

/// Writes `DIR/sweep.sbatch` for the sweep planned in `dir` (made
/// absolute) and creates `DIR/logs/`; returns the script's path and the
/// tasks it covers (empty: nothing left to run, no script written).
pub fn write_sbatch(dir: &Path, opt: &SbatchOptions) -> Result<(PathBuf, Vec<usize>)> {
    let dir = std::path::absolute(dir).map_err(|e| Error::io(dir, e))?;
    if let Some(what) = unusable_in_sbatch(&dir.display().to_string()) {
        return Err(Error::Sweep {
            dir,
            message: format!(
                "its path holds {what}, which an #SBATCH line cannot carry: move or \
                 rename the sweep directory"
            ),
        });
    }
    let plan = SweepPlan::load(&dir)?;
    let mut tasks = Vec::new();
    for t in &plan.tasks {
        let done = matches!(TaskDir::new(&dir, t).status()?, TaskStatus::Done(_));
        if !(opt.unfinished_only && done) {
            tasks.push(t.index);
        }
    }
    let path = dir.join("sweep.sbatch");
    if tasks.is_empty() {
        return Ok((path, tasks));
    }
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).map_err(|e| Error::io(&logs, e))?;
    write_atomic(&path, sbatch_script(&dir, &tasks, opt).as_bytes())?;
    Ok((path, tasks))
}

/// Submits `script` with `sbatch --parsable` and returns the job id.
pub fn submit(script: &Path) -> Result<String> {
    let out = std::process::Command::new("sbatch")
        .arg("--parsable")
        .arg(script)
        .output()
        .map_err(|e| Error::io("sbatch", e))?;
    if !out.status.success() {
        return Err(Error::Sweep {
            dir: script.parent().unwrap_or(script).to_path_buf(),
            message: format!(
                "sbatch failed ({}): {}",
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            ),
        });
    }
    let text = String::from_utf8_lossy(&out.stdout);
    // `--parsable` prints `jobid` or `jobid;cluster`.
    Ok(text.trim().split(';').next().unwrap_or("").to_string())
}
