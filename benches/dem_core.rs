//! dem-core speed on the LAMMPS packing `pack20k.data` (20 000 disks,
//! φ = 0.85): one force evaluation (with dashpots, and without as relaxers
//! use it), one neighbour rebuild, one full damped dynamics step, on one and
//! on two threads.
//!
//! Run: `cargo bench --bench dem_core`. Throughput is in disks per second,
//! i.e. particle-steps/s for `step` (one isolated step) and `run-100-steps`
//! (the steady rate of a dynamics run, rebuilds included).

use criterion::{Criterion, Throughput, criterion_main};
use dem_core::Dashpots;

mod common;

fn bench(c: &mut Criterion) {
    let base = common::pack20k();
    let n = base.particles().len() as u64;
    let pairs = base.neighbors().pairs().len();
    let contacts = base.neighbors().touching();
    eprintln!("pack20k: {n} disks, {pairs} list pairs, {contacts} contacts");
    for threads in [1, 2] {
        let pool = common::pool(threads);
        let mut g = c.benchmark_group(format!("pack20k/{threads}-thread"));
        g.throughput(Throughput::Elements(n));
        // Installing the pool costs microseconds against milliseconds of work.
        let mut s = base.clone();
        g.bench_function("forces", |b| {
            b.iter(|| pool.install(|| s.compute_forces(Dashpots::On).unwrap()))
        });
        let mut s = base.clone();
        g.bench_function("forces-undamped", |b| {
            b.iter(|| pool.install(|| s.compute_forces(Dashpots::Off).unwrap()))
        });
        let mut s = base.clone();
        g.bench_function("rebuild", |b| {
            b.iter(|| pool.install(|| s.rebuild_neighbors().unwrap()))
        });
        let mut s = base.clone();
        let dp = common::lammps_dynamics();
        g.bench_function("step", |b| {
            b.iter(|| pool.install(|| s.run_dynamics(&dp, 1).unwrap()))
        });
        // A run of 100 steps, as dynamics runs: each step's closing and the
        // next step's opening kick share one pass, fused into the packing
        // pass of the evaluation; rebuilds happen as they come.
        let mut s = base.clone();
        g.throughput(Throughput::Elements(100 * n));
        g.sample_size(10);
        g.bench_function("run-100-steps", |b| {
            b.iter(|| pool.install(|| s.run_dynamics(&dp, 100).unwrap()))
        });
        g.finish();
    }
}

#[allow(missing_docs)]
mod group {
    criterion::criterion_group!(benches, super::bench);
}
use group::benches;
criterion_main!(benches);
