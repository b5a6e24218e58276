//! # safe-write: atomic writes that never follow a link they did not make
//!
//! [`AtomicFile`] writes a file so that a reader sees the old content or the
//! whole new one, never a part: the bytes go to a temporary file beside the
//! target, which is synced and then renamed over it, and the directory is
//! synced so that the rename survives a crash.
//!
//! The temporary has a fresh name (`NAME.PID.NONCE.tmp`, [`is_temporary`])
//! and is created exclusively (`O_CREAT | O_EXCL`), which fails on any
//! existing entry — a symbolic link included, dangling or not — instead of
//! opening it: a link planted where a temporary would go, or left from an
//! earlier program, is never written through. The rename replaces a link
//! at the target itself rather than the file it points to. Temporaries
//! left by a killed writer are recognised by their `.tmp` extension and
//! removed by [`remove_temporaries`].

/// The README's code blocks, compiled as doctests (`cargo test --doc`).
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// A moment of [`AtomicFile::commit_with`] at which its hook is called (for
/// fault injection: a test may kill the process there).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Moment {
    /// The temporary is complete and synced, not yet renamed.
    BeforeRename,
    /// The file is in place.
    AfterRename,
}

/// A file being written atomically: write into it, then
/// [`commit`](AtomicFile::commit). Dropped without a commit, it removes its
/// temporary and leaves the target as it was.
#[derive(Debug)]
pub struct AtomicFile {
    target: PathBuf,
    temporary: PathBuf,
    file: Option<BufWriter<File>>,
    renamed: bool,
}

/// How many fresh names [`AtomicFile::create`] tries before it gives up.
const NAME_TRIES: usize = 16;

impl AtomicFile {
    /// Starts writing `path` (its directory is created if missing).
    pub fn create(path: &Path) -> io::Result<AtomicFile> {
        let name = path
            .file_name()
            .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "the path names no file"))?;
        let dir = parent(path);
        std::fs::create_dir_all(dir)?;
        let mut last = None;
        for _ in 0..NAME_TRIES {
            let mut tmp_name = name.to_os_string();
            tmp_name.push(format!(".{}.{:016x}.tmp", std::process::id(), nonce()));
            let temporary = dir.join(tmp_name);
            // create_new is O_CREAT | O_EXCL: it never opens an existing
            // entry, and never follows a symbolic link.
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&temporary)
            {
                Ok(file) => {
                    return Ok(AtomicFile {
                        target: path.to_path_buf(),
                        temporary,
                        file: Some(BufWriter::new(file)),
                        renamed: false,
                    });
                }
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => last = Some(e),
                Err(e) => return Err(e),
            }
        }
        Err(last.unwrap_or_else(|| io::Error::other("no fresh temporary name")))
    }

    /// The file it will replace.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Publishes the file: sync, rename over the target, sync the directory.
    pub fn commit(self) -> io::Result<()> {
        self.commit_with(|_| {})
    }

    /// [`commit`](AtomicFile::commit), calling `hook` at each [`Moment`].
    pub fn commit_with(mut self, mut hook: impl FnMut(Moment)) -> io::Result<()> {
        let file = self.file.take().expect("a file until committed");
        let file = file.into_inner().map_err(io::IntoInnerError::into_error)?;
        file.sync_all()?;
        drop(file);
        hook(Moment::BeforeRename);
        std::fs::rename(&self.temporary, &self.target)?;
        self.renamed = true;
        hook(Moment::AfterRename);
        sync_dir(parent(&self.target))
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file
            .as_mut()
            .expect("a file until committed")
            .write(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file.as_mut().expect("a file until committed").flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        // Not renamed (an error, or abandoned): the temporary goes.
        drop(self.file.take());
        if !self.renamed {
            let _ = std::fs::remove_file(&self.temporary);
        }
    }
}

/// Writes `bytes` to `path` atomically ([`AtomicFile`]).
pub fn write(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_with(path, bytes, |_| {})
}

/// [`write()`], calling `hook` at each [`Moment`] of the commit.
pub fn write_with(path: &Path, bytes: &[u8], hook: impl FnMut(Moment)) -> io::Result<()> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes)?;
    f.commit_with(hook)
}

/// Whether `path` is a temporary of an [`AtomicFile`] (its extension is
/// `tmp`; the fixed `NAME.tmp` of earlier versions included).
pub fn is_temporary(path: &Path) -> bool {
    path.extension().is_some_and(|e| e == "tmp")
}

/// Removes every temporary ([`is_temporary`]) in `dir` that is not a
/// directory — symbolic links themselves, not what they point to — and
/// returns them. A missing `dir` has none. Only for a directory no other
/// process writes into at the moment (one whose lock is held): a live
/// writer's temporary would go too, and its commit fail.
pub fn remove_temporaries(dir: &Path) -> io::Result<Vec<PathBuf>> {
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e),
    };
    let mut removed = Vec::new();
    for entry in entries {
        let entry = entry?;
        let path = entry.path();
        if is_temporary(&path) && !entry.file_type()?.is_dir() {
            std::fs::remove_file(&path)?;
            removed.push(path);
        }
    }
    removed.sort();
    Ok(removed)
}

fn parent(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Syncs a directory, so that a rename in it is durable (where the platform
/// can open a directory).
fn sync_dir(dir: &Path) -> io::Result<()> {
    #[cfg(unix)]
    File::open(dir)?.sync_all()?;
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
}

/// A value no other temporary name of this process, nor likely of another,
/// has taken: the standard library's randomly keyed hasher over a counter.
fn nonce() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let mut h = std::hash::RandomState::new().build_hasher();
    h.write_u64(COUNTER.fetch_add(1, Ordering::Relaxed));
    h.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("safe-write-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[cfg(unix)]
    #[test]
    fn a_link_at_the_old_fixed_temporary_name_or_the_target_is_not_followed() {
        let d = scratch("links");
        let victim = d.join("victim");
        std::fs::write(&victim, b"precious").unwrap();
        let target = d.join("out").join("summary.json");
        std::fs::create_dir_all(target.parent().unwrap()).unwrap();
        std::os::unix::fs::symlink(&victim, d.join("out/summary.json.tmp")).unwrap();
        write(&target, b"new").unwrap();
        assert_eq!(std::fs::read(&victim).unwrap(), b"precious");
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        assert!(!std::fs::symlink_metadata(&target).unwrap().is_symlink());
        // A link at the target is replaced, not written through.
        std::fs::remove_file(&target).unwrap();
        std::os::unix::fs::symlink(&victim, &target).unwrap();
        write(&target, b"newer").unwrap();
        assert_eq!(std::fs::read(&victim).unwrap(), b"precious");
        assert_eq!(std::fs::read(&target).unwrap(), b"newer");
        // The leftover link is a temporary; removing it keeps its target.
        let removed = remove_temporaries(&d.join("out")).unwrap();
        assert_eq!(removed, vec![d.join("out/summary.json.tmp")]);
        assert_eq!(std::fs::read(&victim).unwrap(), b"precious");
    }

    #[test]
    fn the_temporary_of_a_killed_writer_is_recognised_and_removed() {
        let d = scratch("killed");
        let target = d.join("state_0003.bin");
        let mut f = AtomicFile::create(&target).unwrap();
        f.write_all(b"half").unwrap();
        f.flush().unwrap();
        // As a SIGKILL: no destructor runs.
        std::mem::forget(f);
        let left: Vec<PathBuf> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        assert_eq!(left.len(), 1);
        assert!(is_temporary(&left[0]), "{}", left[0].display());
        assert_eq!(remove_temporaries(&d).unwrap(), left);
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0);
        assert!(!target.exists());
    }

    #[test]
    fn an_abandoned_write_leaves_the_old_file_and_no_temporary() {
        let d = scratch("abandon");
        let target = d.join("a.csv");
        std::fs::write(&target, b"old").unwrap();
        let mut f = AtomicFile::create(&target).unwrap();
        f.write_all(b"half").unwrap();
        drop(f);
        assert_eq!(std::fs::read(&target).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        let mut moments = Vec::new();
        write_with(&target, b"new", |m| moments.push(m)).unwrap();
        assert_eq!(moments, [Moment::BeforeRename, Moment::AfterRename]);
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
    }
}
