//! Which tasks this process runs: from `--task`, a Slurm job array, or the
//! rank of a parallel launcher (`srun -n`, `mpirun -np`).

use std::path::Path;

use crate::error::{Error, Result};

/// The tasks one process takes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Assignment {
    /// Task indices, ascending.
    pub tasks: Vec<usize>,
    /// Who assigned them (recorded in each task's result).
    pub launcher: String,
}

/// The launcher environments understood, in order of precedence after
/// `--task` and `SLURM_ARRAY_TASK_ID`: (rank variable, size variable, name).
/// Open MPI's and PMI's come before Slurm's so that `mpirun` inside a Slurm
/// allocation (whose batch step sets `SLURM_PROCID=0`) uses the MPI ranks.
pub const RANK_VARIABLES: [(&str, &str, &str); 3] = [
    ("OMPI_COMM_WORLD_RANK", "OMPI_COMM_WORLD_SIZE", "mpi"),
    ("PMI_RANK", "PMI_SIZE", "pmi"),
    ("SLURM_PROCID", "SLURM_NTASKS", "srun"),
];

/// The tasks of a sweep of `tasks` tasks (in `dir`, named in errors) that
/// this process runs: task `explicit` if given; else `SLURM_ARRAY_TASK_ID`;
/// else, under a launcher of `size` ranks, tasks rank, rank + size, ….
/// `env` reads an environment variable (`std::env::var(..).ok()` in use).
///
/// ```
/// use softshear::sweep::assignment;
/// let env = |k: &str| match k {
///     "OMPI_COMM_WORLD_RANK" => Some("1".to_string()),
///     "OMPI_COMM_WORLD_SIZE" => Some("2".to_string()),
///     _ => None,
/// };
/// let a = assignment("sweep".as_ref(), 5, None, env).unwrap();
/// assert_eq!(a.tasks, [1, 3]);
/// assert_eq!(a.launcher, "mpi rank 1/2");
/// ```
pub fn assignment(
    dir: &Path,
    tasks: usize,
    explicit: Option<usize>,
    env: impl Fn(&str) -> Option<String>,
) -> Result<Assignment> {
    let bad = |message: String| Error::Sweep {
        dir: dir.to_path_buf(),
        message,
    };
    let in_range = |index: usize| {
        if index < tasks {
            Ok(index)
        } else {
            Err(Error::TaskIndex {
                dir: dir.to_path_buf(),
                index,
                tasks,
            })
        }
    };
    let number = |name: &str| -> Result<Option<usize>> {
        match env(name) {
            None => Ok(None),
            Some(v) => v
                .trim()
                .parse()
                .map(Some)
                .map_err(|_| bad(format!("{name}={v:?} is not a task number"))),
        }
    };
    if let Some(i) = explicit {
        return Ok(Assignment {
            tasks: vec![in_range(i)?],
            launcher: "--task".into(),
        });
    }
    if let Some(i) = number("SLURM_ARRAY_TASK_ID")? {
        return Ok(Assignment {
            tasks: vec![in_range(i)?],
            launcher: format!(
                "slurm-array {}",
                env("SLURM_ARRAY_JOB_ID").unwrap_or_default()
            )
            .trim_end()
            .to_string(),
        });
    }
    for (rank_var, size_var, name) in RANK_VARIABLES {
        let Some(rank) = number(rank_var)? else {
            continue;
        };
        let size = number(size_var)?
            .ok_or_else(|| bad(format!("{rank_var} is set but {size_var} is not")))?;
        if rank >= size {
            return Err(bad(format!(
                "{rank_var}={rank} is not below {size_var}={size}"
            )));
        }
        return Ok(Assignment {
            tasks: (rank..tasks).step_by(size).collect(),
            launcher: format!("{name} rank {rank}/{size}"),
        });
    }
    Err(bad(
        "which task? give --task I, or run under a Slurm job array (SLURM_ARRAY_TASK_ID) \
         or a launcher (srun -n, mpirun -np); `softshear sweep local` runs them all here"
            .into(),
    ))
}
