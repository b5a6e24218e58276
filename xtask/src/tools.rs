//! What the tasks share: running cargo, the paper-size run, copying a
//! run's figures into docs/.

use std::process::Command;
use std::time::Instant;

/// Copies the SVG files of `from` into `to` (created): docs/ keeps the
/// SVGs of a run's or a sweep's figures.
pub fn copy_svgs(from: &std::path::Path, to: &std::path::Path) -> Result<(), String> {
    std::fs::create_dir_all(to).map_err(|e| format!("{}: {e}", to.display()))?;
    for entry in std::fs::read_dir(from).map_err(|e| format!("{}: {e}", from.display()))? {
        let p = entry.map_err(|e| e.to_string())?.path();
        if let (Some("svg"), Some(name)) = (p.extension().and_then(|e| e.to_str()), p.file_name()) {
            std::fs::copy(&p, to.join(name)).map_err(|e| format!("{}: {e}", p.display()))?;
        }
    }
    Ok(())
}

/// Runs `cargo args…` with `env` set; whether it succeeded.
pub fn cargo(args: &[&str], env: &[(&str, &str)]) -> bool {
    eprintln!("$ cargo {}", args.join(" "));
    let mut cmd = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    cmd.args(args);
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.status().map(|s| s.success()).unwrap_or(false)
}

/// Builds, then runs the paper-size job with `flags` into `out`; returns
/// the run's wall time (the build excluded), `None` if either failed.
pub fn paper_run(flags: &[&str], out: &str) -> Option<f64> {
    if !cargo(&["build", "--release", "--example", "pure_shear"], &[]) {
        return None;
    }
    let start = Instant::now();
    let mut args = vec![
        "run",
        "--release",
        "--example",
        "pure_shear",
        "--",
        "--out",
        out,
    ];
    args.extend_from_slice(flags);
    cargo(&args, &[]).then(|| start.elapsed().as_secs_f64())
}
