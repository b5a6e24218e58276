//! The snapshot store: every relaxed state of a run, written atomically.
//!
//! Layout of an output directory:
//!
//! | file | content |
//! |---|---|
//! | `config.json` | the [`RunConfig`] (a resumed run must match it) |
//! | `compression.bin` | checkpoint of the compression (latest accepted state) |
//! | `compression.csv` | one line per compression step |
//! | `states/state_NNNN.bin` | the relaxed state at γ = N Δγ (N = 0 is the compressed state) |
//! | `shear.csv` | one line per stored state |
//! | `run.lock` | while a process uses the directory: its host, pid and Slurm job ([`RunDir::lock`]) |
//!
//! Files are written to a temporary name and renamed, so a file is either
//! complete or absent.
//!
//! ## The snapshot format
//!
//! Each `.bin` is the 8-byte magic [`SNAPSHOT_MAGIC`] (`b"SOFTSHR\n"`)
//! followed by a [`Snapshot`] encoded with serde + bincode 2 in its
//! standard configuration: little-endian, integers as variable-length
//! (varint) encodings, `f64` as 8 little-endian IEEE-754 bytes, sequences
//! prefixed by their length, enums by their variant index, fields in
//! declaration order. The first field is [`Snapshot::format_version`]
//! ([`FORMAT_VERSION`]); then the run's [`RunConfig`], the [`Stage`], γ, the
//! cell (h = [[L_x, χ], [0, L_y]] and its cached inverse and reduced basis),
//! the disks (structure of arrays: positions, velocities, angles, angular
//! velocities, radii, masses, wrap counters, …), the contact history
//! ([`ContactHistory`]: i, j, image key, ξ, n_prev), the compression state,
//! the shear log and the relaxation report. A file without the magic is
//! rejected as not a snapshot; one of another version is rejected naming
//! both versions. Reading needs the types of the same version: from Python,
//! export the states instead (`softshear export`, [`crate::export`]).

use std::path::{Path, PathBuf};

use dem_box::Cell;
use dem_core::{ContactHistory, Particles, System};
use dem_relax::RelaxReport;
use serde::{Deserialize, Serialize};

use crate::protocol::{CompressionState, ShearRecord};
use crate::{Error, Result, RunConfig};

/// Version of the snapshot format; bumped on incompatible changes
/// (2: FIRE's parameters carry its inertia, [`dem_relax::FireInertia`];
/// 3: the magic header, the protocol's open choices in the configuration
/// and the jammed flag in the shear log).
pub const FORMAT_VERSION: u32 = 3;

/// The first 8 bytes of every snapshot file.
pub const SNAPSHOT_MAGIC: &[u8; 8] = b"SOFTSHR\n";

/// Which part of the protocol a snapshot belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Stage {
    /// An accepted compression step.
    Compression {
        /// Step number.
        step: usize,
    },
    /// A stored shear state, γ = step · Δγ.
    Shear {
        /// State number (0 = the compressed state).
        step: usize,
    },
}

impl Stage {
    /// The step number within the stage (the state number of a shear state).
    pub fn step(&self) -> usize {
        match *self {
            Stage::Shear { step } | Stage::Compression { step } => step,
        }
    }
}

/// One relaxed state with everything needed to continue from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// [`FORMAT_VERSION`] at writing.
    pub format_version: u32,
    /// The run's configuration.
    pub config: RunConfig,
    /// Where in the protocol.
    pub stage: Stage,
    /// Pure-shear strain γ of the cell.
    pub gamma: f64,
    /// The cell.
    pub cell: Cell,
    /// The disks (positions, angles, wrap counters; at rest).
    pub particles: Particles,
    /// The tangential history of every contact.
    pub history: Vec<ContactHistory>,
    /// The compression's log and adaptive-step state.
    pub compression: CompressionState,
    /// Summary of every shear state up to this one.
    pub shear_log: Vec<ShearRecord>,
    /// The relaxation that produced this state.
    pub relax: Option<RelaxReport>,
}

impl Snapshot {
    /// The snapshot of `sys` at the given stage.
    pub fn of(
        sys: &System,
        config: &RunConfig,
        stage: Stage,
        compression: &CompressionState,
        shear_log: &[ShearRecord],
        relax: Option<RelaxReport>,
    ) -> Snapshot {
        Snapshot {
            format_version: FORMAT_VERSION,
            config: *config,
            stage,
            gamma: sys.cell().pure_shear_strain(),
            cell: sys.cell().clone(),
            particles: sys.particles().clone(),
            history: sys.history(),
            compression: compression.clone(),
            shear_log: shear_log.to_vec(),
            relax,
        }
    }

    /// Rebuilds the system (neighbour list and history) from the snapshot,
    /// with the contact law of its stage ([`RunConfig::compression_contact`]
    /// while compressing).
    pub fn system(&self) -> Result<System> {
        let contact = match self.stage {
            Stage::Compression { .. } => self.config.compression_contact(),
            Stage::Shear { .. } => self.config.contact,
        };
        Ok(System::from_parts(
            self.cell.clone(),
            self.particles.clone(),
            contact,
            self.config.skin,
            &self.history,
        )?)
    }

    /// Encodes: [`SNAPSHOT_MAGIC`], then bincode 2 (see the module docs).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut bytes = SNAPSHOT_MAGIC.to_vec();
        bincode::serde::encode_into_std_write(self, &mut bytes, bincode::config::standard())
            .expect("snapshot types serialise infallibly");
        bytes
    }

    /// Decodes, checking the format version; `path` names the source in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Snapshot> {
        let Some(bytes) = bytes.strip_prefix(SNAPSHOT_MAGIC.as_slice()) else {
            return Err(Error::Store {
                path: path.to_path_buf(),
                message: "not a softshear snapshot (no SOFTSHR magic header)".into(),
            });
        };
        let (snap, _): (Snapshot, usize) =
            bincode::serde::decode_from_slice(bytes, bincode::config::standard()).map_err(|e| {
                Error::Store {
                    path: path.to_path_buf(),
                    message: format!("not a softshear snapshot of format {FORMAT_VERSION}: {e}"),
                }
            })?;
        if snap.format_version != FORMAT_VERSION {
            return Err(Error::Store {
                path: path.to_path_buf(),
                message: format!(
                    "snapshot format {} is not the supported {FORMAT_VERSION}",
                    snap.format_version
                ),
            });
        }
        Ok(snap)
    }

    /// Writes the snapshot atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        write_atomic(path, &self.to_bytes())
    }

    /// Reads a snapshot file.
    pub fn load(path: &Path) -> Result<Snapshot> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        Snapshot::from_bytes(&bytes, path)
    }
}

/// Writes `bytes` to `path` through a temporary file and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    let mut f = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
    f.write_all(bytes).map_err(|e| Error::io(&tmp, e))?;
    f.sync_all().map_err(|e| Error::io(&tmp, e))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// The files of one output directory.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunDir {
    root: PathBuf,
}

impl RunDir {
    /// The store rooted at `root` (created on first write).
    pub fn new(root: impl Into<PathBuf>) -> RunDir {
        RunDir { root: root.into() }
    }

    /// The directory.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// `config.json`.
    pub fn config_path(&self) -> PathBuf {
        self.root.join("config.json")
    }

    /// `compression.bin`.
    pub fn compression_path(&self) -> PathBuf {
        self.root.join("compression.bin")
    }

    /// `states/state_NNNN.bin` of shear state `step`.
    pub fn state_path(&self, step: usize) -> PathBuf {
        self.root
            .join("states")
            .join(format!("state_{step:04}.bin"))
    }

    /// Numbers of the stored shear states, ascending.
    pub fn stored_states(&self) -> Result<Vec<usize>> {
        let dir = self.root.join("states");
        let Ok(rd) = std::fs::read_dir(&dir) else {
            return Ok(Vec::new());
        };
        let mut out = Vec::new();
        for entry in rd {
            let entry = entry.map_err(|e| Error::io(&dir, e))?;
            let name = entry.file_name();
            let name = name.to_string_lossy();
            let num = name
                .strip_prefix("state_")
                .and_then(|s| s.strip_suffix(".bin"));
            if let Some(k) = num.and_then(|s| s.parse().ok()) {
                out.push(k);
            }
        }
        out.sort_unstable();
        Ok(out)
    }

    /// Loads shear state `step`.
    pub fn load_state(&self, step: usize) -> Result<Snapshot> {
        Snapshot::load(&self.state_path(step))
    }

    /// Writes `config.json`, or checks that an existing one equals `config`
    /// — except for a larger `shear.gamma_max`, which extends the run (the
    /// stored states are the first states of the longer run) and is
    /// written.
    pub fn claim(&self, config: &RunConfig) -> Result<()> {
        let path = self.config_path();
        let text = serde_json::to_string_pretty(config).expect("config serialises");
        match std::fs::read_to_string(&path) {
            Ok(existing) => {
                let old: RunConfig = serde_json::from_str(&existing).map_err(|e| Error::Store {
                    path: path.clone(),
                    message: format!("unreadable run configuration: {e}"),
                })?;
                // A finished (or unfinished) run may be extended to a larger
                // γ_max: its stored states are those of the longer run.
                let mut extended = old;
                extended.shear.gamma_max = config.shear.gamma_max;
                if extended == *config && config.shear.gamma_max > old.shear.gamma_max {
                    return write_atomic(&path, text.as_bytes());
                }
                if old != *config {
                    let a = serde_json::to_value(old).expect("config serialises");
                    let b = serde_json::to_value(config).expect("config serialises");
                    return Err(Error::ConfigMismatch {
                        dir: self.root.clone(),
                        what: first_difference(&a, &b, ""),
                    });
                }
                Ok(())
            }
            Err(_) => write_atomic(&path, text.as_bytes()),
        }
    }
}

fn first_difference(a: &serde_json::Value, b: &serde_json::Value, at: &str) -> String {
    match (a, b) {
        (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
            for (k, va) in x {
                match y.get(k) {
                    Some(vb) if vb == va => {}
                    Some(vb) => return first_difference(va, vb, &format!("{at}.{k}")),
                    None => return format!("{at}.{k} missing"),
                }
            }
            format!("{at}: extra fields")
        }
        _ => format!("{}: stored {a}, requested {b}", at.trim_start_matches('.')),
    }
}

/// Who holds a run directory: written into its `run.lock`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LockHolder {
    /// Host name of the holding process.
    pub host: String,
    /// Its process id.
    pub pid: u32,
    /// When it took the lock, seconds since the Unix epoch.
    pub since: u64,
    /// `SLURM_JOB_ID` (and `_ARRAY_TASK_ID`) if it ran under Slurm.
    pub slurm_job: Option<String>,
}

impl LockHolder {
    fn this_process() -> LockHolder {
        let job = std::env::var("SLURM_JOB_ID").ok().map(|j| {
            match std::env::var("SLURM_ARRAY_TASK_ID") {
                Ok(t) => format!("{j}_{t}"),
                Err(_) => j,
            }
        });
        LockHolder {
            host: host_name(),
            pid: std::process::id(),
            since: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
            slurm_job: job,
        }
    }

    /// Whether the holder is known to be gone: it ran on this host and its
    /// process no longer exists (checked through `/proc`, so only on
    /// Linux; elsewhere, and for other hosts, a holder counts as alive).
    pub fn is_stale(&self) -> bool {
        cfg!(target_os = "linux")
            && self.host == host_name()
            && !Path::new(&format!("/proc/{}", self.pid)).exists()
    }
}

impl std::fmt::Display for LockHolder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "pid {} on {} since {}", self.pid, self.host, self.since)?;
        if let Some(job) = &self.slurm_job {
            write!(f, " (Slurm job {job})")?;
        }
        Ok(())
    }
}

/// The host name (`/proc/sys/kernel/hostname`, `HOSTNAME`, or `unknown`).
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".into())
}

/// The state of a run directory's lock.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LockState {
    /// No process holds it.
    Free,
    /// A live (or not checkable) process holds it.
    Held(LockHolder),
    /// The holder ran on this host and is gone (killed): the next run
    /// takes the lock over.
    Stale(LockHolder),
}

/// Exclusive use of a run directory; released when dropped.
#[derive(Debug)]
pub struct RunLock {
    path: PathBuf,
}

impl Drop for RunLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

impl RunDir {
    /// `run.lock`.
    pub fn lock_path(&self) -> PathBuf {
        self.root.join("run.lock")
    }

    /// Who holds the directory, if anyone.
    pub fn lock_state(&self) -> LockState {
        let Ok(text) = std::fs::read_to_string(self.lock_path()) else {
            return LockState::Free;
        };
        match serde_json::from_str::<LockHolder>(&text) {
            Ok(h) if h.is_stale() => LockState::Stale(h),
            Ok(h) => LockState::Held(h),
            // Being written right now (created, not yet filled) or foreign.
            Err(_) => LockState::Held(LockHolder {
                host: "unknown".into(),
                pid: 0,
                since: 0,
                slurm_job: None,
            }),
        }
    }

    /// Takes the directory for this process (creating it): fails with
    /// [`Error::Locked`] while another live process holds it, takes over a
    /// stale lock (holder gone from this host).
    pub fn lock(&self) -> Result<RunLock> {
        use std::io::Write;
        std::fs::create_dir_all(&self.root).map_err(|e| Error::io(&self.root, e))?;
        let path = self.lock_path();
        let text = serde_json::to_string(&LockHolder::this_process()).expect("lock serialises");
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    f.write_all(text.as_bytes())
                        .and_then(|()| f.sync_all())
                        .map_err(|e| Error::io(&path, e))?;
                    return Ok(RunLock { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    match self.lock_state() {
                        LockState::Stale(_) => {
                            let _ = std::fs::remove_file(&path);
                        }
                        LockState::Held(holder) => {
                            return Err(Error::Locked {
                                dir: self.root.clone(),
                                holder: holder.to_string(),
                                lock: path,
                            });
                        }
                        LockState::Free => {}
                    }
                }
                Err(e) => return Err(Error::io(&path, e)),
            }
        }
        Err(Error::Locked {
            dir: self.root.clone(),
            holder: "a process that keeps retaking it".into(),
            lock: path,
        })
    }
}
