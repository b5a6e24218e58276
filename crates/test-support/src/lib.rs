//! What the workspace's tests share (`publish = false`, a dev-dependency
//! only).
//!
//! - [`scratch`] and [`scratch_dir`]: a fresh path under the system's
//!   temporary directory, unique to the test binary, the process and the
//!   name, so tests running in parallel never share one.
//! - [`dir_contents`]: every file under a directory with its bytes, for
//!   bit-for-bit comparisons of outputs.
//! - [`outside_tool_missing`]: how a test that needs a tool from outside
//!   the workspace (Slurm, mpirun, pandas, `/dev/full`) reacts to its
//!   absence: it skips with the reason, except under CI (`CI` set), where
//!   it fails, so a CI run cannot pass without checking it.
//! - [`fuzz`]: the byte, line and number edits the file-reader fuzz tests
//!   apply to valid files.

pub mod fuzz;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A path under the temporary directory that does not exist:
/// `softshear-<test binary>-<process id>-<name>`, removed with everything
/// in it if an earlier run left it behind.
///
/// ```
/// let p = test_support::scratch("doc");
/// assert!(!p.exists());
/// assert!(p.file_name().unwrap().to_str().unwrap().ends_with("-doc"));
/// ```
pub fn scratch(name: &str) -> PathBuf {
    let binary = std::env::current_exe()
        .ok()
        .and_then(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .unwrap_or_default();
    // Cargo names test binaries `<target>-<hash>`: the target is enough.
    let binary = binary.split('-').next().unwrap_or("test").to_string();
    let p = std::env::temp_dir().join(format!("softshear-{binary}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    let _ = std::fs::remove_file(&p);
    p
}

/// [`scratch`], created as an empty directory.
///
/// ```
/// let d = test_support::scratch_dir("doc-dir");
/// assert!(d.is_dir() && std::fs::read_dir(&d).unwrap().next().is_none());
/// ```
pub fn scratch_dir(name: &str) -> PathBuf {
    let p = scratch(name);
    std::fs::create_dir_all(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    p
}

/// Every file under `dir` (recursively), by path relative to it, with its
/// bytes, except those whose relative path `skip` says to leave out.
///
/// ```
/// let d = test_support::scratch_dir("doc-contents");
/// std::fs::create_dir(d.join("sub")).unwrap();
/// std::fs::write(d.join("sub/a"), b"x").unwrap();
/// std::fs::write(d.join("b.lock"), b"").unwrap();
/// let files = test_support::dir_contents(&d, |p| p.extension().is_some_and(|e| e == "lock"));
/// assert_eq!(files.len(), 1);
/// assert_eq!(files[std::path::Path::new("sub/a")], b"x");
/// ```
pub fn dir_contents(dir: &Path, skip: impl Fn(&Path) -> bool) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(
        root: &Path,
        dir: &Path,
        skip: &dyn Fn(&Path) -> bool,
        out: &mut BTreeMap<PathBuf, Vec<u8>>,
    ) {
        let entries = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        for e in entries {
            let p = e.unwrap().path();
            let rel = p.strip_prefix(root).unwrap().to_path_buf();
            if skip(&rel) {
                continue;
            }
            if p.is_dir() {
                walk(root, &p, skip, out);
            } else {
                let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                out.insert(rel, bytes);
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &skip, &mut out);
    out
}

/// Whether CI is running these tests (`CI` set and not empty: CI services
/// set `CI=true`).
pub fn under_ci() -> bool {
    std::env::var_os("CI").is_some_and(|v| !v.is_empty())
}

/// Call where a test finds a tool from outside the workspace missing:
/// outside CI it prints `skipped: <why>` and returns, so the test can
/// return; under CI ([`under_ci`]) it panics with the reason, because a CI
/// run must check what the test checks.
///
/// ```
/// // Outside CI this only prints; the doc test runs with CI unset or set,
/// // so it checks the branch it is on.
/// let r = std::panic::catch_unwind(|| test_support::outside_tool_missing("no frobnicator"));
/// assert_eq!(r.is_err(), test_support::under_ci());
/// ```
pub fn outside_tool_missing(why: &str) {
    if under_ci() {
        panic!("required under CI (CI is set): {why}");
    }
    eprintln!("skipped: {why}");
}
