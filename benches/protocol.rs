//! The real workload: shear steps of the paper protocol
//! ([`softshear::RunConfig::paper`], 20 000 disks) on one and on two
//! threads, timed step by step.
//!
//! The states the steps start from are made once by the protocol itself
//! (seeded random packing, compression, shear up to the first timed step)
//! and cached in `<target>/bench-cache/paper-n<N>-s<seed>`, so reruns skip
//! the compression; a cache of another configuration is made again. Each
//! thread count then resumes [`softshear::run`] on its own copy of the
//! cached states with γ_max extended one step at a time, alternating the
//! thread counts step by step (this VM's speed drifts by minutes, so the
//! two counts see the same moments), and each `shear_state` callback is
//! timed: the wall time of a step covers the system rebuilt from the
//! previous state, the strain step, the FIRE relaxation, the state saved and
//! the logs written (the part outside FIRE is measured once and printed).
//! Iterations are deterministic: both thread counts relax the same states
//! in the same number of iterations, which the bench checks.
//!
//! Run: `cargo bench --bench protocol`. Environment:
//! - `PROTOCOL_FROM` (default 20): the state the first timed step starts
//!   from. State 20 is γ = 0.01, where the stress ratio has saturated: the
//!   40 steps from there to γ = 0.03 are two thirds of the paper protocol
//!   and need 3 963 iterations each on average (seed 1), against 2 616 for
//!   the first 20 (`PROTOCOL_FROM=0` times those). The first run makes the
//!   cache up to this state (the compression and 20 shear steps: 210 s on
//!   two threads of the project's 2-core AMD EPYC VM, shared at a load
//!   average of 5); a cache made for a later state serves every earlier one.
//! - `PROTOCOL_STEPS` (default 5): shear steps timed per thread count (steps
//!   21–25 of seed 1 need 4 046 iterations on average; the timed part takes
//!   about 40 s on that VM).
//! - `PROTOCOL_THREADS` (default `1,2`), `PROTOCOL_N` (default 20 000),
//!   `PROTOCOL_SEED` (default 1).
//! - `BENCH_IDLE` (unset: no waiting), e.g. `0.9`: before each timed step,
//!   wait until 90 % of the machine's CPU time was idle over 2 s (at most
//!   `BENCH_IDLE_WAIT` seconds, default 900). Each row prints the idle
//!   fraction before it: on a shared machine a busy third process makes two
//!   threads slower than one.

mod common;

use common::runs::{
    TimedStep, cpu_model, ensure_cached, fresh_copy, load_average, mean, median, paper_config,
    shear_to, step_overhead, wait_for_idle,
};

fn main() {
    let n = common::env_count("PROTOCOL_N", 20_000);
    let seed = common::env_count("PROTOCOL_SEED", 1) as u64;
    let from = common::env_count("PROTOCOL_FROM", 20);
    let steps = common::env_count("PROTOCOL_STEPS", 5).max(1);
    let threads = common::runs::env_list("PROTOCOL_THREADS", &[1, 2]);
    let config = paper_config(n, seed);
    println!(
        "protocol bench: {} · {n} disks, seed {seed}, Δγ = {}, {steps} steps from state {from} (γ = {:.4})",
        cpu_model(),
        config.shear.dgamma,
        from as f64 * config.shear.dgamma
    );

    let cached = common::pool(2).install(|| ensure_cached(&config, from));
    println!("cached states: {}", cached.dir.display());
    if let Some(c) = cached.compression {
        println!(
            "compression when the cache was made: {:.1} s, {} FIRE iterations in {} steps, {} threads",
            c.seconds, c.iterations, c.steps, c.threads
        );
    }
    let (rebuild, save) = step_overhead(&cached.dir, from);
    println!(
        "per step outside FIRE (state {from}): system rebuilt from the snapshot {:.1} ms, snapshot saved {:.1} ms",
        1e3 * rebuild,
        1e3 * save
    );

    let runs: Vec<_> = threads
        .iter()
        .map(|&t| {
            let dir = common::runs::cache_root().join(format!("work-protocol-{t}"));
            fresh_copy(&config, &cached.dir, from, &dir);
            (t, common::pool(t), dir)
        })
        .collect();
    println!("load average at the start: {}", load_average());
    println!(
        "{:>7} {:>5} {:>8} {:>10} {:>9} {:>12} {:>11}",
        "threads", "step", "γ", "iterations", "wall (s)", "ms/iteration", "idle before"
    );
    let mut timed: Vec<Vec<TimedStep>> = vec![Vec::new(); runs.len()];
    'steps: for k in 1..=steps {
        for (i, (t, pool, dir)) in runs.iter().enumerate() {
            let idle = wait_for_idle().unwrap_or(f64::NAN);
            let new = shear_to(&config, dir, from + k, pool);
            if new.is_empty() {
                println!("the run ended before state {} (unjammed)", from + k);
                break 'steps;
            }
            for s in &new {
                let r = &s.record;
                println!(
                    "{t:>7} {:>5} {:>8.5} {:>10} {:>9.3} {:>12.3} {idle:>11.2}",
                    r.step,
                    r.gamma,
                    r.iterations,
                    s.seconds,
                    1e3 * s.seconds / r.iterations.max(1) as f64
                );
            }
            timed[i].extend(new);
        }
    }

    println!();
    println!(
        "{:>7} {:>5} {:>10} {:>10} {:>9} {:>12} {:>9} {:>10} {:>12}",
        "threads",
        "steps",
        "mean iter",
        "max iter",
        "wall (s)",
        "ms/iteration",
        "speed-up",
        "efficiency",
        "median ratio"
    );
    let wall = |v: &[TimedStep]| v.iter().map(|s| s.seconds).sum::<f64>();
    let base = runs.iter().position(|(t, _, _)| *t == 1);
    for (i, (t, _, _)) in runs.iter().enumerate() {
        let v = &timed[i];
        let iters: Vec<f64> = v.iter().map(|s| s.record.iterations as f64).collect();
        let total_iter: f64 = iters.iter().sum();
        let max_iter = v.iter().map(|s| s.record.iterations).max().unwrap_or(0);
        let (speedup, efficiency, ratio) = match base {
            Some(b) if b != i && timed[b].len() == v.len() => {
                let s = wall(&timed[b]) / wall(v);
                let ratios: Vec<f64> = timed[b]
                    .iter()
                    .zip(v)
                    .map(|(one, this)| one.seconds / this.seconds)
                    .collect();
                (
                    format!("{s:.3}"),
                    format!("{:.3}", s / *t as f64),
                    format!("{:.3}", median(&ratios)),
                )
            }
            _ => ("–".into(), "–".into(), "–".into()),
        };
        println!(
            "{t:>7} {:>5} {:>10.0} {max_iter:>10} {:>9.2} {:>12.3} {speedup:>9} {efficiency:>10} {ratio:>12}",
            v.len(),
            mean(&iters),
            wall(v),
            1e3 * wall(v) / total_iter.max(1.0),
        );
    }
    let same = timed.windows(2).all(|w| {
        w[0].iter()
            .map(|s| s.record.iterations)
            .eq(w[1].iter().map(|s| s.record.iterations))
    });
    println!("load average at the end: {}", load_average());
    println!(
        "iterations identical on every thread count: {}",
        if same { "yes" } else { "NO" }
    );
    assert!(
        same,
        "the protocol is deterministic: the thread counts must agree"
    );
    for (_, _, dir) in &runs {
        std::fs::remove_dir_all(dir).expect("remove the copy");
    }
}
