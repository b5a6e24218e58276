//! Steady rate of damped dynamics on the LAMMPS packing `pack20k.data`
//! (20 000 disks, the contact law of the LAMMPS reference runs, Δt = 0.05,
//! drag 0.2): 30 blocks of 100 steps on one and on two threads, each block
//! timed on its own. The fastest block is the machine's undisturbed speed
//! (this project's VM slows down by up to 50 % for minutes at a time, which
//! criterion's means in `benches/dem_core.rs` average over); the median and
//! the whole-run rate (rebuilds included) say how typical it is. The
//! positions' checksum is the same on every thread count.
//!
//! Run: `cargo bench --bench step_rate` (prints a table; set `BLOCKS` to
//! change the number of blocks).

use std::time::Instant;

use dem_core::System;

mod common;

/// FNV-1a over the bits of every position.
fn checksum(s: &System) -> u64 {
    s.particles()
        .positions()
        .iter()
        .flat_map(|r| [r.x.to_bits(), r.y.to_bits()])
        .fold(0xcbf2_9ce4_8422_2325, |h, b| {
            (h ^ b).wrapping_mul(0x0000_0100_0000_01b3)
        })
}

fn main() {
    let blocks = common::env_count("BLOCKS", 30).max(1);
    let dp = common::lammps_dynamics();
    println!(
        "{:>7} {:>9} {:>11} {:>11} {:>11} {:>14} {:>8} {:>18}",
        "threads",
        "disks",
        "best (ms)",
        "median",
        "whole run",
        "best (steps/s)",
        "rebuilds",
        "checksum"
    );
    for threads in [1, 2] {
        let pool = common::pool(threads);
        pool.install(|| {
            let mut s = common::pack20k();
            let n = s.particles().len();
            let builds = s.neighbors().builds();
            let start = Instant::now();
            let mut per_step: Vec<f64> = (0..blocks)
                .map(|_| {
                    let t = Instant::now();
                    s.run_dynamics(&dp, 100).expect("dynamics");
                    t.elapsed().as_secs_f64() / 100.0
                })
                .collect();
            let whole = start.elapsed().as_secs_f64() / (100 * blocks) as f64;
            per_step.sort_by(f64::total_cmp);
            let (best, median) = (per_step[0], per_step[blocks / 2]);
            println!(
                "{threads:>7} {n:>9} {:>11.3} {:>11.3} {:>11.3} {:>14.3e} {:>8} {:>18x}",
                best * 1e3,
                median * 1e3,
                whole * 1e3,
                n as f64 / best,
                s.neighbors().builds() - builds,
                checksum(&s)
            );
        });
    }
}
