//! Exclusive use of a run directory: an advisory lock on `run.lock`.
//!
//! The lock is the kernel's (`flock` through [`fs4`]), so it is released
//! when its holder exits in any way, `kill -9` included, and a second
//! process cannot take it while the first lives — on this host, and on
//! others where the file system supports locks (NFS v4, Lustre and GPFS
//! do). The file's content only says who holds it (host, pid, Slurm job),
//! for the message the second process prints; a holder that ends normally
//! empties it. A file that names a holder while nobody holds the lock is
//! what a killed process leaves: [`LockState::Stale`].

use std::fs::File;
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

use fs4::TryLockError;
use serde::{Deserialize, Serialize};

use super::run_dir::RunDir;
use crate::error::{Error, Result};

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

    /// The holder named in a lock file's text (`None` if empty or foreign).
    fn parse(text: &str) -> Option<LockHolder> {
        serde_json::from_str(text).ok()
    }
}

impl std::fmt::Display for LockHolder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "pid {} on {} since {}",
            self.pid,
            self.host,
            utc_date(self.since)
        )?;
        if let Some(job) = &self.slurm_job {
            write!(f, " (Slurm job {job})")?;
        }
        Ok(())
    }
}

/// `secs` after the Unix epoch as a UTC date, `2026-12-21 13:05:09 UTC`
/// (the civil calendar from the day count, proleptic Gregorian).
fn utc_date(secs: u64) -> String {
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Howard Hinnant's civil_from_days, for days ≥ 0.
    let z = days + 719_468;
    let era = z / 146_097;
    let doe = z % 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + u64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02} {:02}:{:02}:{:02} UTC",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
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
    /// A live process holds it (named, if it has written its name yet).
    Held(Option<LockHolder>),
    /// Nobody holds it, but the file names a holder: that process was
    /// killed. The next run takes the lock.
    Stale(LockHolder),
}

/// Exclusive use of a run directory, held until dropped.
#[derive(Debug)]
pub struct RunLock {
    file: File,
    path: PathBuf,
}

impl RunLock {
    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // Empty the file first: once unlocked, it names nobody. The file
        // itself stays — removing it would let a process that opened it
        // before the removal lock an unlinked inode beside a new one.
        let _ = self.file.set_len(0);
        let _ = fs4::FileExt::unlock(&self.file);
    }
}

/// How often [`RunDir::lock`] retries a busy lock before giving up, and
/// how long it waits between tries: `softshear sweep status` takes the lock
/// for an instant to tell a stale file from a live holder.
const LOCK_TRIES: usize = 10;
const LOCK_RETRY: std::time::Duration = std::time::Duration::from_millis(20);

fn try_lock(file: &File) -> std::io::Result<bool> {
    // Fully qualified: from Rust 1.89 `File` has an inherent `try_lock`
    // of another signature that would shadow the trait's.
    match fs4::FileExt::try_lock(file) {
        Ok(()) => Ok(true),
        Err(TryLockError::WouldBlock) => Ok(false),
        Err(TryLockError::Error(e)) => Err(e),
    }
}

/// Opens the lock file for reading and writing (creating it if `create`),
/// refusing anything but a regular file of its own: a symbolic link
/// (`O_NOFOLLOW`), or a hard link to a file elsewhere, would make the
/// holder's name overwrite, and its exit truncate, a file outside the run.
fn open_lock_file(path: &Path, create: bool) -> Result<File> {
    let mut options = std::fs::OpenOptions::new();
    options
        .read(true)
        .write(true)
        .create(create)
        .truncate(false);
    #[cfg(unix)]
    std::os::unix::fs::OpenOptionsExt::custom_flags(&mut options, libc::O_NOFOLLOW);
    let refuse = |what: &str| Error::Store {
        path: path.to_path_buf(),
        message: format!(
            "{what}: not used as a lock, so that no file outside the run is written (remove it)"
        ),
    };
    let file = match options.open(path) {
        Ok(file) => file,
        Err(_) if std::fs::symlink_metadata(path).is_ok_and(|m| m.is_symlink()) => {
            return Err(refuse("is a symbolic link"));
        }
        Err(e) => return Err(Error::io(path, e)),
    };
    let meta = file.metadata().map_err(|e| Error::io(path, e))?;
    if !meta.is_file() {
        return Err(refuse("is not a regular file"));
    }
    #[cfg(unix)]
    if std::os::unix::fs::MetadataExt::nlink(&meta) > 1 {
        return Err(refuse("has other hard links"));
    }
    Ok(file)
}

fn read_holder(file: &mut File) -> Option<LockHolder> {
    let mut text = String::new();
    file.rewind().ok()?;
    file.read_to_string(&mut text).ok()?;
    LockHolder::parse(&text)
}

impl RunDir {
    /// `run.lock`.
    pub fn lock_path(&self) -> PathBuf {
        self.root().join("run.lock")
    }

    /// Who holds the directory, if anyone (a lock file that is not a
    /// regular file of its own is not opened: [`RunDir::lock`] refuses it).
    pub fn lock_state(&self) -> LockState {
        let Ok(mut file) = open_lock_file(&self.lock_path(), false) else {
            return LockState::Free;
        };
        match try_lock(&file) {
            Ok(true) => {
                let holder = read_holder(&mut file);
                let _ = fs4::FileExt::unlock(&file);
                holder.map_or(LockState::Free, LockState::Stale)
            }
            Ok(false) => LockState::Held(read_holder(&mut file)),
            Err(_) => LockState::Free,
        }
    }

    /// Takes the directory for this process (creating it) and writes this
    /// process's name into the lock file. Fails at once with
    /// [`Error::Locked`], naming the holder, while another process holds
    /// it; takes over a lock whose holder was killed. A `run.lock` that is
    /// a symbolic link, a hard link or not a regular file is refused
    /// ([`Error::Store`]), never written through.
    pub fn lock(&self) -> Result<RunLock> {
        std::fs::create_dir_all(self.root()).map_err(|e| Error::io(self.root(), e))?;
        let path = self.lock_path();
        let mut file = open_lock_file(&path, true)?;
        let lock_error = |e: std::io::Error| Error::Io {
            path: path.clone(),
            source: std::io::Error::new(
                e.kind(),
                format!("cannot lock (does the file system support locks?): {e}"),
            ),
        };
        for attempt in 0..LOCK_TRIES {
            if try_lock(&file).map_err(lock_error)? {
                let text = serde_json::to_string(&LockHolder::this_process())
                    .expect("lock holder serialises");
                file.set_len(0)
                    .and_then(|()| file.rewind())
                    .and_then(|()| file.write_all(text.as_bytes()))
                    .and_then(|()| file.sync_all())
                    .map_err(|e| Error::io(&path, e))?;
                return Ok(RunLock { file, path });
            }
            if attempt + 1 < LOCK_TRIES {
                std::thread::sleep(LOCK_RETRY);
            }
        }
        let holder = read_holder(&mut file).map_or_else(
            || "a process that has not written its name yet".into(),
            |h| h.to_string(),
        );
        Err(Error::Locked {
            dir: self.root().to_path_buf(),
            holder,
            lock: path,
        })
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn lock_dates_are_calendar_dates() {
        assert_eq!(super::utc_date(0), "1970-01-01 00:00:00 UTC");
        assert_eq!(super::utc_date(951_782_400), "2000-02-29 00:00:00 UTC");
        assert_eq!(super::utc_date(1_798_200_309), "2026-12-25 12:05:09 UTC");
    }
}
