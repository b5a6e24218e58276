//! Repository automation: `cargo xtask <task>`.
//!
//! - `ci`: every step of the continuous integration (fmt, clippy with
//!   warnings denied with and without default features, the rust-version
//!   build, docs with warnings denied, the test suite, the Python package,
//!   the portable build); `.ci/run` starts the services and calls it.
//! - `paper [args…]`: the paper-size run (20 000 disks) in release mode into
//!   `out/paper`, then its analysis and report; prints the wall time.
//! - `reproduction`: the paper run and the calibrated preset's, then
//!   `docs/reproduction.md` and `docs/reproduction-paper-match.md` from
//!   their reports (commit, CPU, wall time) with their figures beside them.
//! - `sensitivity`: the sweeps of the sensitivity study (resumable), then
//!   `docs/sensitivity.md` from their merged tables and figures.
//! - `bench`: every benchmark but `scaling` (criterion benches, the relaxation
//!   table, the paper protocol's shear steps); `cargo bench --bench scaling`
//!   takes about an hour on a 2-core machine the first time (its caches).

mod ci;
mod reproduction;
mod sensitivity;
mod tools;

use std::process::ExitCode;

use tools::{cargo, paper_run};

fn paper(extra: &[String]) -> bool {
    let mut flags = vec!["--paper"];
    flags.extend(extra.iter().map(String::as_str));
    let seconds = paper_run(&flags, "out/paper");
    if let Some(s) = seconds {
        eprintln!("paper run: {s:.1} s wall time");
    }
    seconds.is_some()
}

fn bench() -> bool {
    cargo(&["bench", "--bench", "dem_core"], &[])
        && cargo(&["bench", "--bench", "step_rate"], &[])
        && cargo(&["bench", "--bench", "vs_lammps"], &[])
        && cargo(&["bench", "--bench", "machine"], &[])
        && cargo(&["bench", "--bench", "relax"], &[])
        && cargo(&["bench", "--bench", "protocol"], &[])
        && cargo(&["bench", "--bench", "analyse"], &[])
        && cargo(&["bench", "-p", "forcestat", "--bench", "fits"], &[])
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let ok = match args.first().map(String::as_str) {
        Some("ci") => ci::ci(),
        Some("paper") => paper(&args[1..]),
        Some("reproduction") => reproduction::reproduction(),
        Some("sensitivity") => sensitivity::sensitivity(),
        Some("bench") => bench(),
        _ => {
            eprintln!(
                "usage: cargo xtask <ci | paper [pure_shear args…] | reproduction | sensitivity | bench>"
            );
            false
        }
    };
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
