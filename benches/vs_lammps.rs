//! softshear against LAMMPS on this machine, in paired runs: the damped
//! dynamics of `pack20k.data` (20 000 disks, the contact law of the LAMMPS
//! reference runs, Δt = 0.05, skin 0.3) run by LAMMPS
//! (`benches/lammps/in.damped`: `gran/hooke/history`, `nve/sphere disc`,
//! `fix viscous 0.2`) and by softshear (`System::run_dynamics`, drag 0.2)
//! alternately, one process against one thread and two processes against
//! two threads, so that both see the same state of the machine. This VM
//! slows down by up to 50 % for minutes at a time; the ratio of a pair's
//! times cancels that, the absolute rates do not.
//!
//! Both runs take the same steps from the same packing: `WARMUP` untimed
//! steps, then `STEPS` timed ones, neighbour rebuilds included. LAMMPS's
//! time is its own "Loop time" of the timed run (setup and file reading
//! excluded), softshear's the wall time of `run_dynamics`. The two drags
//! differ in form (LAMMPS's force −0.2 v, softshear's rate −0.2 m v, and
//! on ω too); the cost of a step does not depend on it.
//!
//! Run: `cargo bench --bench vs_lammps` (needs `lmp` with the GRANULAR
//! package and `mpirun` on the path, e.g. Debian's `apt-get install
//! lammps`; `LMP` and `MPIRUN` override the commands, `ROUNDS`, `STEPS`
//! and `WARMUP` the sizes; without LAMMPS it says so and exits).

use std::path::Path;
use std::process::Command;
use std::time::Instant;

mod common;

use common::runs::median;

/// LAMMPS's loop time (s) of the last run of `in.damped` on `procs`
/// processes, or why it could not be had.
fn lammps_seconds(procs: usize, warmup: usize, steps: usize) -> Result<f64, String> {
    let lmp = std::env::var("LMP").unwrap_or_else(|_| "lmp".into());
    let input = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/lammps/in.damped");
    let data = common::lammps_file("pack20k.data");
    let mut cmd = if procs == 1 {
        Command::new(&lmp)
    } else {
        let mut c = Command::new(std::env::var("MPIRUN").unwrap_or_else(|_| "mpirun".into()));
        c.args(["-np", &procs.to_string(), &lmp]);
        // Open MPI refuses root without these (containers run as root).
        c.env("OMPI_ALLOW_RUN_AS_ROOT", "1")
            .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1");
        c
    };
    cmd.arg("-in")
        .arg(&input)
        .arg("-var")
        .arg("data")
        .arg(&data)
        .args(["-var", "warmup", &warmup.to_string()])
        .args(["-var", "steps", &steps.to_string()])
        .args(["-log", "none"]);
    let out = cmd.output().map_err(|e| format!("cannot run {lmp}: {e}"))?;
    let text = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        return Err(format!("{lmp} failed: {text}"));
    }
    // "Loop time of 5.88113 on 1 procs for 3000 steps with 20000 atoms"
    let line = text
        .lines()
        .rev()
        .find(|l| l.starts_with("Loop time of"))
        .ok_or_else(|| format!("no loop time in the output of {lmp}"))?;
    let words: Vec<&str> = line.split_whitespace().collect();
    let field = |k: usize| words.get(k).and_then(|w| w.parse::<f64>().ok());
    match (field(3), field(5), field(8)) {
        (Some(seconds), Some(p), Some(s)) if p == procs as f64 && s == steps as f64 => Ok(seconds),
        _ => Err(format!("unexpected line: {line}")),
    }
}

/// softshear's wall time (s) of `steps` damped steps after `warmup`, on a
/// pool of `threads`.
fn softshear_seconds(threads: usize, warmup: usize, steps: usize) -> f64 {
    let dp = common::lammps_dynamics();
    common::pool(threads).install(|| {
        let mut s = common::pack20k();
        s.run_dynamics(&dp, warmup).expect("dynamics");
        let t = Instant::now();
        s.run_dynamics(&dp, steps).expect("dynamics");
        t.elapsed().as_secs_f64()
    })
}

fn main() {
    let rounds = common::env_count("ROUNDS", 5).max(1);
    let steps = common::env_count("STEPS", 3000).max(1);
    let warmup = common::env_count("WARMUP", 200);
    let disks = 20_000.0;
    if let Err(e) = lammps_seconds(1, 1, 1) {
        println!("vs_lammps: LAMMPS is not available ({e}); nothing measured");
        return;
    }
    println!("{warmup} + {steps} steps of pack20k per run, {rounds} rounds");
    println!(
        "{:>5} {:>7} {:>14} {:>14} {:>8}",
        "round", "threads", "LAMMPS (p-s/s)", "softshear", "ratio"
    );
    let mut ratios = [Vec::new(), Vec::new()];
    let mut rates = [Vec::new(), Vec::new()];
    for round in 1..=rounds {
        for (t, threads) in [1, 2].into_iter().enumerate() {
            let lammps = match lammps_seconds(threads, warmup, steps) {
                Ok(s) => s,
                Err(e) => {
                    println!("vs_lammps: {e}");
                    return;
                }
            };
            let ours = softshear_seconds(threads, warmup, steps);
            let rate = |s: f64| disks * steps as f64 / s;
            println!(
                "{round:>5} {threads:>7} {:>14.3e} {:>14.3e} {:>8.2}",
                rate(lammps),
                rate(ours),
                lammps / ours
            );
            ratios[t].push(lammps / ours);
            rates[t].push((rate(lammps), rate(ours)));
        }
    }
    for (t, threads) in [1, 2].into_iter().enumerate() {
        let r = &ratios[t];
        let lo = r.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = r.iter().copied().fold(0.0, f64::max);
        let lammps = median(&rates[t].iter().map(|x| x.0).collect::<Vec<_>>());
        let ours = median(&rates[t].iter().map(|x| x.1).collect::<Vec<_>>());
        println!(
            "{threads} thread(s): softshear / LAMMPS = {:.2} (median; range {lo:.2}–{hi:.2}); \
             median rates {lammps:.3e} / {ours:.3e} particle-steps/s",
            median(r)
        );
    }
}
