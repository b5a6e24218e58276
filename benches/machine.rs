//! What the machine does with two threads, independent of softshear: the
//! time a cache line takes from one core to the other (two threads passing
//! one atomic counter back and forth) and whether compute-bound work runs
//! as fast on two threads as on one (independent multiply-add chains). The
//! explanation of the two-thread figures in docs/performance.md rests on
//! these two numbers.
//!
//! Run: `cargo bench --bench machine`.

use std::hint::black_box;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// One-way time (ns) of a cache line between two threads: the mean of
/// half-round-trips of a counter that each thread bumps when it sees the
/// other's value.
fn line_transfer_ns(round_trips: u64) -> f64 {
    let flag = AtomicU64::new(0);
    let start = Instant::now();
    std::thread::scope(|s| {
        s.spawn(|| {
            for i in 0..round_trips {
                while flag.load(Ordering::Acquire) != 2 * i + 1 {
                    std::hint::spin_loop();
                }
                flag.store(2 * i + 2, Ordering::Release);
            }
        });
        for i in 0..round_trips {
            flag.store(2 * i + 1, Ordering::Release);
            while flag.load(Ordering::Acquire) != 2 * i + 2 {
                std::hint::spin_loop();
            }
        }
    });
    start.elapsed().as_secs_f64() * 1e9 / (2 * round_trips) as f64
}

/// Seconds for `threads` threads to each run the same compute-bound loop
/// (16 independent multiply-add chains, no memory traffic).
fn compute_seconds(threads: usize, iterations: u64) -> f64 {
    let start = Instant::now();
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| {
                let mut x = [1.0f64; 16];
                for _ in 0..iterations {
                    for v in &mut x {
                        *v = *v * 1.000_000_001 + 1e-12;
                    }
                }
                black_box(x);
            });
        }
    });
    start.elapsed().as_secs_f64()
}

fn main() {
    for _ in 0..3 {
        println!(
            "cache line between two threads: {:.0} ns one way",
            line_transfer_ns(500_000)
        );
    }
    for _ in 0..3 {
        let (one, two) = (
            compute_seconds(1, 100_000_000),
            compute_seconds(2, 100_000_000),
        );
        println!(
            "compute-bound loop: {one:.3} s on one thread, {two:.3} s on two (each the same work): {:.2}× the rate",
            2.0 * one / two
        );
    }
}
