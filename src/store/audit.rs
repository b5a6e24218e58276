//! What a run checks in its directory before it goes on.
//!
//! A run resumes only from states it can trust. [`RunDir::audit`], called
//! under the directory's lock at every start of [`crate::run`]:
//! 1. removes the temporary files of interrupted writes (`*.tmp`: nobody
//!    else writes here while the lock is held);
//! 2. checks every stored state's header — magic, version, length,
//!    checksum ([`SnapshotHeader::read`]) — and that it belongs to this
//!    configuration ([`RunConfig::identity`]) and is the state its name
//!    says ([`Snapshot::stage_in`]: two states swapped, or one copied over
//!    another, are out of order), in order from state 0: the trusted
//!    states are the longest run 0, 1, …, k of states that pass;
//! 3. decodes and validates the last trusted state ([`Snapshot::load`]),
//!    stepping back while that fails;
//! 4. moves every other state file — the first untrusted one and all after
//!    it, which were computed from it or come after a gap — to
//!    `quarantine/`, with a `.reason` file beside it. They are recomputed
//!    from the last trusted state, bit for bit what an uninterrupted run
//!    stores.
//!
//! The caller then rewrites the CSV logs from the last trusted state
//! ([`RunDir::write_logs`]): the states are the truth, the logs are derived.
//! Every action is an [`IntegrityEvent`], which the run hands to its
//! [`crate::Observer`]: nothing is skipped silently.

use std::path::{Path, PathBuf};

use super::files::{remove_temporaries_in, write_atomic};
use super::run_dir::RunDir;
use super::snapshot::{Snapshot, SnapshotHeader, Stage};
use crate::error::{Error, Result};
use crate::simulation::config::RunConfig;

/// Something a run found in its directory and repaired.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum IntegrityEvent {
    /// A file could not be trusted and was moved aside (to be recomputed).
    Quarantined {
        /// Where it was.
        file: PathBuf,
        /// Where it is now.
        moved_to: PathBuf,
        /// Why it was not trusted.
        reason: String,
    },
    /// The temporary file of an interrupted write was removed.
    RemovedTemporary(PathBuf),
    /// A log did not match the stored states and was rewritten from them.
    RewroteLog(PathBuf),
    /// A file the stored states need was missing (or is half recomputed)
    /// and is recomputed.
    Restored {
        /// The file.
        file: PathBuf,
        /// Why it is recomputed.
        reason: String,
    },
}

impl std::fmt::Display for IntegrityEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            IntegrityEvent::Quarantined {
                file,
                moved_to,
                reason,
            } => write!(
                f,
                "{} is not trusted ({reason}): moved to {}, recomputed",
                file.display(),
                moved_to.display()
            ),
            IntegrityEvent::RemovedTemporary(p) => {
                write!(f, "{}: removed (an interrupted write)", p.display())
            }
            IntegrityEvent::RewroteLog(p) => {
                write!(f, "{}: rewritten from the stored states", p.display())
            }
            IntegrityEvent::Restored { file, reason } => {
                write!(f, "{} is recomputed ({reason})", file.display())
            }
        }
    }
}

/// What [`RunDir::audit`] found.
#[derive(Debug, Clone, Default)]
pub struct Audit {
    /// What it repaired.
    pub events: Vec<IntegrityEvent>,
    /// The last trusted shear state (`None`: none; the run starts with, or
    /// goes on with, the compression).
    pub last: Option<Snapshot>,
}

impl RunDir {
    /// `quarantine/`.
    pub fn quarantine_dir(&self) -> PathBuf {
        self.root().join("quarantine")
    }

    /// Moves `file` into `quarantine/` (as `NAME`, or `NAME.1`, `NAME.2`, …
    /// if taken) and writes `NAME.reason` beside it.
    pub fn quarantine(&self, file: &Path, reason: &str) -> Result<IntegrityEvent> {
        let dir = self.quarantine_dir();
        std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        let name = file
            .file_name()
            .map_or_else(|| "file".into(), |n| n.to_string_lossy().into_owned());
        let moved_to = (0..)
            .map(|k| match k {
                0 => dir.join(&name),
                k => dir.join(format!("{name}.{k}")),
            })
            .find(|p| !p.exists())
            .expect("an unused name");
        std::fs::rename(file, &moved_to).map_err(|e| Error::io(file, e))?;
        let mut why = moved_to.clone().into_os_string();
        why.push(".reason");
        write_atomic(Path::new(&why), format!("{reason}\n").as_bytes())?;
        Ok(IntegrityEvent::Quarantined {
            file: file.to_path_buf(),
            moved_to,
            reason: reason.to_string(),
        })
    }

    /// Removes the temporary files of interrupted writes in the directory,
    /// `states/`, `analysis/` and `figures/` (links themselves, never what
    /// they point to).
    pub fn remove_temporaries(&self) -> Result<Vec<IntegrityEvent>> {
        let mut events = Vec::new();
        for sub in ["", "states", "analysis", "figures"] {
            let removed = remove_temporaries_in(&self.root().join(sub))?;
            events.extend(removed.into_iter().map(IntegrityEvent::RemovedTemporary));
        }
        Ok(events)
    }

    /// Checks the stored states against `config` and moves aside what
    /// cannot be trusted (see the module docs).
    pub fn audit(&self, config: &RunConfig) -> Result<Audit> {
        let mut events = self.remove_temporaries()?;
        let identity = config.identity();
        let stored = self.stored_states()?;
        // The first stored file that is not the next trusted state, and why.
        let mut untrusted: Option<(usize, String)> = None;
        for (pos, &k) in stored.iter().enumerate() {
            let why = if k != pos {
                Some(format!("state {pos} is missing"))
            } else {
                self.distrust(k, identity)
            };
            if let Some(why) = why {
                untrusted = Some((pos, why));
                break;
            }
        }
        let mut trusted = untrusted.as_ref().map_or(stored.len(), |(pos, _)| *pos);
        if let Some((pos, why)) = untrusted {
            for (n, &k) in stored[pos..].iter().enumerate() {
                let reason = match n {
                    0 if stored[pos] == pos => why.clone(),
                    _ => format!("it comes after an untrusted state ({why})"),
                };
                events.push(self.quarantine(&self.state_path(k), &reason)?);
            }
        }
        let last = loop {
            if trusted == 0 {
                break None;
            }
            let k = stored[trusted - 1];
            match self.load_state(k) {
                Ok(snap) => break Some(snap),
                Err(e) => {
                    events.push(self.quarantine(&self.state_path(k), &e.to_string())?);
                    trusted -= 1;
                }
            }
        };
        Ok(Audit { events, last })
    }

    /// Why the file of state `k` cannot be trusted by a run of the
    /// configuration `identity` (`None`: it can, as far as its header and
    /// stage tell): a failed header check, another configuration, or
    /// another state than its name says (states swapped, or one copied over
    /// another).
    fn distrust(&self, k: usize, identity: u64) -> Option<String> {
        let path = self.state_path(k);
        let bytes = match std::fs::read(&path) {
            Ok(bytes) => bytes,
            Err(e) => return Some(Error::io(&path, e).to_string()),
        };
        let stage = SnapshotHeader::read(&bytes, &path)
            .and_then(|h| Ok((h.config_identity, Snapshot::stage_in(&bytes, &path)?)));
        match stage {
            Err(e) => Some(e.to_string()),
            Ok((id, _)) if id != identity => {
                Some("written by a run of another configuration".into())
            }
            Ok((_, Stage::Shear { step })) if step == k => None,
            Ok((_, stage)) => Some(format!(
                "out of order: the file of state {k} holds {}",
                stage_name(stage)
            )),
        }
    }

    /// The compression checkpoint, if one is stored and can be trusted for
    /// `config`; an untrusted one is moved aside (the compression starts
    /// over) and reported in `events`.
    pub fn trusted_checkpoint(
        &self,
        config: &RunConfig,
        events: &mut Vec<IntegrityEvent>,
    ) -> Result<Option<Snapshot>> {
        let path = self.compression_path();
        if !path.exists() {
            return Ok(None);
        }
        let why = match Snapshot::load(&path) {
            Ok(snap) if snap.config.identity() == config.identity() => return Ok(Some(snap)),
            Ok(_) => "written by a run of another configuration".to_string(),
            Err(e) => e.to_string(),
        };
        events.push(self.quarantine(&path, &why)?);
        Ok(None)
    }
}

/// A stage in words: `shear state 5`, `compression step 12`.
fn stage_name(stage: Stage) -> String {
    match stage {
        Stage::Shear { step } => format!("shear state {step}"),
        Stage::Compression { step } => format!("compression step {step}"),
    }
}
