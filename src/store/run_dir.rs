//! [`RunDir`]: the paths of a run directory, its stored states read and
//! checked, its logs rewritten from a snapshot, and its configuration
//! claimed (the lock is [`super::lock`]'s, the resume audit
//! [`super::audit`]'s).

use std::path::{Path, PathBuf};

use super::files::{write_atomic, write_csv};
use super::snapshot::{Snapshot, SnapshotHeader, Stage};
use crate::error::{Error, Result};
use crate::simulation::config::RunConfig;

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

    /// `shear.csv`.
    pub fn shear_log_path(&self) -> PathBuf {
        self.root.join("shear.csv")
    }

    /// `compression.csv`.
    pub fn compression_log_path(&self) -> PathBuf {
        self.root.join("compression.csv")
    }

    /// Loads and checks shear state `step` ([`Snapshot::load`]).
    pub fn load_state(&self, step: usize) -> Result<Snapshot> {
        let snap = Snapshot::load(&self.state_path(step))?;
        if snap.stage != (Stage::Shear { step }) {
            return Err(Error::Store {
                path: self.state_path(step),
                message: format!("holds {:?}, not shear state {step}", snap.stage),
            });
        }
        Ok(snap)
    }

    /// The stored shear states for an analysis, checked: they must be the
    /// states 0, 1, …, k without gaps, of one run (every header names the
    /// configuration identity of state 0) and pass the checks a header
    /// allows alone ([`SnapshotHeader::peek_file`]: only the headers are
    /// read; each payload's checksum is verified when the state is loaded).
    /// Otherwise an error names the first
    /// missing or foreign state and says how to repair the directory (run
    /// it again: a resume recomputes it). Returns the state numbers.
    pub fn checked_series(&self) -> Result<Vec<usize>> {
        use rayon::prelude::*;
        let steps = self.stored_states()?;
        if steps.is_empty() {
            return Err(self.no_states());
        }
        let repair = "run the protocol on the directory again to recompute it";
        if let Some((k, _)) = steps.iter().enumerate().find(|&(k, &s)| k != s) {
            return Err(Error::Store {
                path: self.state_path(k),
                message: format!(
                    "missing ({} states stored, not numbered 0 … {}): {repair}",
                    steps.len(),
                    steps.len() - 1
                ),
            });
        }
        let headers: Vec<SnapshotHeader> = steps
            .par_iter()
            .map(|&k| SnapshotHeader::peek_file(&self.state_path(k)))
            .collect::<Result<_>>()?;
        let identity = headers[0].config_identity;
        if let Some(k) = headers.iter().position(|h| h.config_identity != identity) {
            return Err(Error::Store {
                path: self.state_path(k),
                message: format!("belongs to another configuration than state 0: {repair}"),
            });
        }
        Ok(steps)
    }

    /// Why a directory without stored shear states has nothing to read:
    /// it does not exist, is no run, or holds a compression in progress.
    fn no_states(&self) -> Error {
        let message = if !self.root.is_dir() {
            "does not exist, or is not a directory"
        } else if self.compression_path().exists() {
            "holds no shear state yet: its run is still compressing, or was stopped while \
             compressing (run it to the end first)"
        } else if self.config_path().exists() {
            "holds no stored state (run the protocol first)"
        } else {
            "is not a run directory (no config.json, no states/)"
        };
        Error::Store {
            path: self.root.clone(),
            message: message.into(),
        }
    }

    /// Writes the CSV logs of the run from a stored snapshot: `shear.csv`
    /// from its shear log (a shear state) and `compression.csv` from its
    /// compression log. Returns the logs whose content changed.
    pub fn write_logs(&self, snap: &Snapshot) -> Result<Vec<PathBuf>> {
        let mut changed = Vec::new();
        let path = self.compression_log_path();
        if write_csv(&path, &snap.compression.log)? {
            changed.push(path);
        }
        if let Stage::Shear { .. } = snap.stage {
            let path = self.shear_log_path();
            if write_csv(&path, &snap.shear_log)? {
                changed.push(path);
            }
        }
        Ok(changed)
    }

    /// The configuration of what the directory holds: `config.json`'s if
    /// it names the same run as the first state (or the compression
    /// checkpoint) — it may extend γ_max — else that snapshot's; the
    /// snapshots come first, since `config.json` may be deleted or edited.
    /// `None` for an empty directory.
    pub fn stored_config(&self) -> Result<Option<RunConfig>> {
        let path = self.config_path();
        let json = match std::fs::read_to_string(&path) {
            Ok(text) => Some(
                serde_json::from_str::<RunConfig>(&text).map_err(|e| Error::Store {
                    path: path.clone(),
                    message: format!("unreadable run configuration: {e}"),
                }),
            ),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => return Err(Error::io(&path, e)),
        };
        let snapshot = [self.state_path(0), self.compression_path()]
            .iter()
            .find_map(|p| Snapshot::load(p).ok())
            .map(|s| s.config);
        match (snapshot, json) {
            (Some(s), Some(Ok(j))) if j.identity() == s.identity() => Ok(Some(j)),
            (Some(s), _) => Ok(Some(s)),
            (None, json) => json.transpose(),
        }
    }

    /// Takes the directory for `config`: checks that what it holds
    /// ([`RunDir::stored_config`]) is a run of `config` — or of `config`
    /// with a smaller `shear.gamma_max`, which `config` extends (the stored
    /// states are the first states of the longer run) — and writes
    /// `config.json`.
    pub fn claim(&self, config: &RunConfig) -> Result<()> {
        if let Some(old) = self.stored_config()? {
            // A finished (or unfinished) run may be extended to a larger
            // γ_max: its stored states are those of the longer run.
            let mut extended = old;
            extended.shear.gamma_max = config.shear.gamma_max;
            let extends = extended == *config && config.shear.gamma_max > old.shear.gamma_max;
            if old != *config && !extends {
                // With the keys left out at their defaults spelled out, so
                // that a difference there names both values.
                let mut a = serde_json::to_value(old).expect("config serialises");
                let mut b = serde_json::to_value(config).expect("config serialises");
                crate::simulation::config::spell_out_unset(&mut a);
                crate::simulation::config::spell_out_unset(&mut b);
                return Err(Error::ConfigMismatch {
                    dir: self.root.clone(),
                    what: first_difference(&a, &b, ""),
                });
            }
        }
        let text = serde_json::to_string_pretty(config).expect("config serialises");
        if std::fs::read(self.config_path()).ok().as_deref() != Some(text.as_bytes()) {
            write_atomic(&self.config_path(), text.as_bytes())?;
        }
        Ok(())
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
            match y.keys().find(|k| !x.contains_key(*k)) {
                Some(k) => format!("{at}.{k} only requested"),
                None => format!("{at}: extra fields"),
            }
        }
        _ => format!("{}: stored {a}, requested {b}", at.trim_start_matches('.')),
    }
}
