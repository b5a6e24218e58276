//! `cargo xtask ci`: every step of the continuous integration, in order.
//! `.ci/run` starts the services (a one-node Slurm cluster, mpirun, the
//! Python readers) and then calls this.
//!
//! Under CI (`CI` set, as CI services set it) a step that cannot run here
//! (no rustup for the rust-version check, no python3 for the Python step)
//! fails the run; elsewhere it is skipped with the reason. The tests that
//! need an outside tool follow the same rule (`test_support::outside_tool_missing`).

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use crate::tools::cargo;

/// Whether CI is running (`CI` set and not empty).
fn under_ci() -> bool {
    std::env::var_os("CI").is_some_and(|v| !v.is_empty())
}

/// A step that could not run here: a failure under CI, a skip elsewhere.
fn cannot_run(step: &str, why: &str) -> bool {
    if under_ci() {
        eprintln!("{step}: {why} (required under CI)");
        false
    } else {
        eprintln!("{step}: {why}; skipped outside CI");
        true
    }
}

fn step(title: &str) {
    eprintln!("== {title}");
}

fn run(program: &str, args: &[&str], env: &[(&str, &str)]) -> bool {
    eprintln!("$ {program} {}", args.join(" "));
    let mut cmd = Command::new(program);
    cmd.args(args);
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.status().map(|s| s.success()).unwrap_or(false)
}

/// The crates' declared minimum Rust (`rust-version` in Cargo.toml).
fn rust_version() -> Option<String> {
    let manifest = std::fs::read_to_string("Cargo.toml").ok()?;
    manifest.lines().find_map(|l| {
        let v = l.strip_prefix("rust-version = \"")?;
        Some(v.trim_end_matches('"').to_string())
    })
}

fn msrv() -> bool {
    step("rust-version (the crates' declared minimum) builds");
    let Some(v) = rust_version() else {
        eprintln!("no rust-version in Cargo.toml");
        return false;
    };
    let installed = Command::new("rustup")
        .args(["toolchain", "install", &v, "--profile", "minimal"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !installed {
        return cannot_run("rust-version", &format!("rustup cannot install Rust {v}"));
    }
    // The rustup proxy on PATH picks the toolchain from `+v`; the outer
    // cargo's own toolchain variables would override it.
    eprintln!("$ cargo +{v} check --workspace --lib --bins");
    let ok = Command::new("cargo")
        .env_remove("RUSTUP_TOOLCHAIN")
        .env_remove("RUSTC")
        .env_remove("RUSTDOC")
        .env("CARGO_TARGET_DIR", "target/msrv")
        .args([&format!("+{v}"), "check", "--workspace", "--lib", "--bins"])
        .status()
        .is_ok_and(|s| s.success());
    // No later step reads it; the disk it holds is better left to the tests.
    let _ = std::fs::remove_dir_all("target/msrv");
    ok
}

/// The README's `pip install ./python` into a fresh virtual environment,
/// pytest against the command `cargo test` built, and the Python examples.
fn python() -> bool {
    step("Python: pip install ./python into a fresh virtual environment, pytest, the examples");
    let has_venv = Command::new("python3")
        .args(["-m", "venv", "--help"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_venv {
        return cannot_run("Python", "python3 with venv is missing");
    }
    let root = std::env::current_dir().expect("the working directory");
    let _ = std::fs::remove_dir_all("target/py-ci");
    let venv = Path::new("target/py-ci/venv");
    let bin = |name: &str| venv.join("bin").join(name).display().to_string();
    let set_up = run("python3", &["-m", "venv", &venv.display().to_string()], &[])
        && run(&bin("pip"), &["install", "-q", "--upgrade", "pip"], &[]);
    if !set_up {
        return cannot_run("Python", "the virtual environment could not be set up");
    }
    let t = Instant::now();
    if !run(&bin("pip"), &["install", "-q", "./python"], &[]) {
        return cannot_run("Python", "pip install ./python failed");
    }
    eprintln!("pip install ./python: {:.0} s", t.elapsed().as_secs_f64());
    // pytest, what the package uses when present (tqdm, pandas) and what
    // the examples' figures need (matplotlib).
    let extras = ["install", "-q", "pytest", "tqdm", "pandas", "matplotlib"];
    if !run(&bin("pip"), &extras, &[]) {
        return cannot_run(
            "Python",
            "pip could not install pytest, tqdm, pandas, matplotlib",
        );
    }
    let softshear = std::env::var("SOFTSHEAR_BIN")
        .unwrap_or_else(|_| root.join("target/debug/softshear").display().to_string());
    let python = bin("python");
    let t = Instant::now();
    let ok = run(
        &python,
        &["-m", "pytest", "-q", "python/tests"],
        &[("SOFTSHEAR_BIN", &softshear)],
    );
    eprintln!("pytest: {:.0} s", t.elapsed().as_secs_f64());
    let t = Instant::now();
    let ok =
        ok && run(
            &python,
            &[
                "examples/python/quickstart.py",
                "--out",
                "target/py-ci/quickstart",
            ],
            &[],
        ) && run(
            &python,
            &[
                "examples/python/photoelastic.py",
                "--out",
                "target/py-ci/photoelastic",
            ],
            &[],
        );
    eprintln!("examples: {:.0} s", t.elapsed().as_secs_f64());
    ok
}

/// Every step; stops at the first that fails.
pub fn ci() -> bool {
    let t = Instant::now();
    let ok = {
        step("cargo fmt --check");
        cargo(&["fmt", "--all", "--check"], &[])
    } && {
        step("cargo clippy -D warnings");
        cargo(
            &[
                "clippy",
                "--workspace",
                "--all-targets",
                "--",
                "-D",
                "warnings",
            ],
            &[],
        )
    } && {
        step("without default features (no command, no figures, no argmin solver)");
        cargo(
            &[
                "clippy",
                "--workspace",
                "--no-default-features",
                "--all-targets",
                "--",
                "-D",
                "warnings",
            ],
            &[],
        )
    } && msrv()
        && {
            step("cargo doc (warnings denied)");
            cargo(
                &["doc", "--workspace", "--no-deps"],
                &[("RUSTDOCFLAGS", "-D warnings")],
            )
        }
        && {
            step("tests (the README's test command)");
            cargo(&["test", "--workspace"], &[])
        }
        && python()
        && {
            step(
                "the portable build (x86-64, no AVX): dem-core's tests, the kernel checksum pinned for the native build included",
            );
            cargo(
                &["test", "-p", "dem-core"],
                &[
                    ("RUSTFLAGS", "-C target-cpu=x86-64"),
                    ("CARGO_TARGET_DIR", "target/portable"),
                ],
            )
        };
    eprintln!(
        "== ci {} after {:.0} s",
        if ok { "passed" } else { "FAILED" },
        t.elapsed().as_secs_f64()
    );
    ok
}
