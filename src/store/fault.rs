//! Fault injection for the crash tests: `SOFTSHEAR_FAULT_KILL=N:before`
//! (or `N:after`) makes the process kill itself with SIGKILL at its N-th
//! atomic write (1-based), just before or just after the rename that
//! publishes the file; `SOFTSHEAR_FAULT_LOG=FILE` appends the path of
//! every atomic write to FILE, so that a test knows which write is which.
//! Unset, as in any normal use, they cost one environment lookup per
//! process.

use std::sync::OnceLock;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Where in [`super::write_atomic`] a fault may strike.
pub(super) use safe_write::Moment;

/// The variable that arms the fault.
const VAR: &str = "SOFTSHEAR_FAULT_KILL";

/// The variable that names the write log.
const LOG_VAR: &str = "SOFTSHEAR_FAULT_LOG";

fn write_log() -> Option<&'static std::path::Path> {
    static LOG: OnceLock<Option<std::path::PathBuf>> = OnceLock::new();
    LOG.get_or_init(|| std::env::var_os(LOG_VAR).map(Into::into))
        .as_deref()
}

fn armed() -> Option<(usize, Moment)> {
    static ARMED: OnceLock<Option<(usize, Moment)>> = OnceLock::new();
    *ARMED.get_or_init(|| {
        let text = std::env::var(VAR).ok()?;
        let (n, at) = text.split_once(':')?;
        let moment = match at {
            "before" => Moment::BeforeRename,
            "after" => Moment::AfterRename,
            _ => return None,
        };
        Some((n.parse().ok()?, moment))
    })
}

/// Counts atomic writes (at [`Moment::BeforeRename`]) and kills the
/// process where the armed fault says.
pub(super) fn at_write(path: &std::path::Path, moment: Moment) {
    static WRITES: AtomicUsize = AtomicUsize::new(0);
    if let Some(log) = write_log()
        && moment == Moment::BeforeRename
    {
        use std::io::Write;
        if let Ok(mut f) = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(log)
        {
            let _ = writeln!(f, "{}", path.display());
        }
    }
    let Some((n, at)) = armed() else {
        return;
    };
    let count = if moment == Moment::BeforeRename {
        WRITES.fetch_add(1, Ordering::SeqCst) + 1
    } else {
        WRITES.load(Ordering::SeqCst)
    };
    if count == n && moment == at {
        // SIGKILL, as `kill -9` would: no destructor, no flush, no unlock
        // but the kernel's. `kill(1)` keeps the crate free of `unsafe`.
        let _ = std::process::Command::new("kill")
            .args(["-KILL", &std::process::id().to_string()])
            .status();
        loop {
            std::thread::park();
        }
    }
}
