//! Parallel passes that keep each thread on the same disks from pass to
//! pass (whether a pass is worth splitting is `reduce::runs_serially`).
//!
//! A damped step makes three parallel passes over the same disks (packing
//! with the integrator's kicks, the contact kernel, the cross-pair gather).
//! Data that one core wrote and another reads next moves between their
//! caches, which is slow when the cores share no cache, and a work-stealing
//! split that hands the blocks to whichever thread is free moves most of
//! them (docs/performance.md has the measurements). [`run_segmented`]
//! instead cuts each pass's task list (in disk order) into one contiguous
//! segment per thread, of equal cost, and a thread always takes the same
//! segment (the calling thread the first, as in rayon's own splitting), so
//! the disks a thread packs are, but for the segments' ends and stolen
//! tasks, the disks whose pairs it evaluates and whose forces it gathers.
//! Threads that finish early help from the back of the segment with the
//! most tasks left, where each segment keeps its cheapest tasks.
//!
//! ## Invariant
//! Which thread runs a task does not change its result, and results are
//! returned in task order, so passes are bit-identical for any pool.

use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::pair_list::BLOCK;
use crate::reduce::PARALLEL_MIN_DISKS;

// The splitting threshold (`reduce::PARALLEL_MIN_DISKS`) is three blocks.
const _: () = assert!(PARALLEL_MIN_DISKS == 3 * BLOCK);

/// A segment's remaining tasks `front..back`, packed in one atomic word
/// (front in the low half).
struct Cursor(AtomicU64);

impl Cursor {
    fn new(front: usize, back: usize) -> Cursor {
        Cursor(AtomicU64::new(pack(front, back)))
    }

    /// Tasks left.
    fn left(&self) -> usize {
        let (f, b) = unpack(self.0.load(Ordering::Relaxed));
        b - f
    }

    /// Takes the first task (`from_front`) or the last one, if any is left.
    fn take(&self, from_front: bool) -> Option<usize> {
        let mut cur = self.0.load(Ordering::Relaxed);
        loop {
            let (f, b) = unpack(cur);
            if f >= b {
                return None;
            }
            let (next, got) = if from_front {
                (pack(f + 1, b), f)
            } else {
                (pack(f, b - 1), b - 1)
            };
            match self
                .0
                .compare_exchange_weak(cur, next, Ordering::Relaxed, Ordering::Relaxed)
            {
                Ok(_) => return Some(got),
                Err(seen) => cur = seen,
            }
        }
    }
}

fn pack(front: usize, back: usize) -> u64 {
    (front as u64) | ((back as u64) << 32)
}

fn unpack(w: u64) -> (usize, usize) {
    ((w & 0xffff_ffff) as usize, (w >> 32) as usize)
}

/// Cuts tasks of costs `costs` (in order) into `parts` contiguous segments
/// of nearly equal total cost; returns the `parts + 1` boundaries.
fn segment_bounds(costs: &[usize], parts: usize) -> Vec<usize> {
    let total: usize = costs.iter().sum();
    let mut bounds = Vec::with_capacity(parts + 1);
    bounds.push(0);
    let mut acc = 0;
    let mut k = 0;
    for p in 1..parts {
        // First task whose cumulative cost passes p / parts of the total.
        let target = total * p / parts;
        while k < costs.len() && acc + costs[k] / 2 < target {
            acc += costs[k];
            k += 1;
        }
        bounds.push(k);
    }
    bounds.push(costs.len());
    bounds
}

/// Runs `tasks` in order on the calling thread if `serial`, else as
/// [`run_segmented`] does; the results, in task order, are the same.
pub(crate) fn run_tasks<T: Send, R: Send>(
    serial: bool,
    tasks: Vec<T>,
    cost: impl Fn(&T) -> usize,
    run: impl Fn(T) -> R + Sync,
) -> Vec<R> {
    if serial {
        tasks.into_iter().map(run).collect()
    } else {
        run_segmented(tasks, cost, run)
    }
}

/// Runs `tasks` on every thread of the current rayon pool and returns their
/// results in task order. `cost` is a task's relative cost (segments are
/// cut to equal cost; within a segment the costliest tasks run first).
/// The calling pool thread runs segment 0 and pool thread t segment
/// t − caller (mod threads); called from outside the pool, thread t runs
/// segment t. So passes over the same disks keep each disk on one thread;
/// see the module doc.
fn run_segmented<T: Send, R: Send>(
    tasks: Vec<T>,
    cost: impl Fn(&T) -> usize,
    run: impl Fn(T) -> R + Sync,
) -> Vec<R> {
    let n = tasks.len();
    let threads = rayon::current_num_threads().max(1);
    if threads == 1 || n <= 1 {
        return tasks.into_iter().map(run).collect();
    }
    let costs: Vec<usize> = tasks.iter().map(&cost).collect();
    let bounds = segment_bounds(&costs, threads);
    // Each segment's tasks, costliest first (ties in task order), in slots
    // that a thread empties when it takes one.
    let mut order: Vec<usize> = (0..n).collect();
    for s in 0..threads {
        order[bounds[s]..bounds[s + 1]].sort_by_key(|&k| std::cmp::Reverse(costs[k]));
    }
    let mut tasks: Vec<Option<T>> = tasks.into_iter().map(Some).collect();
    let slots: Vec<Mutex<Option<(usize, T)>>> = order
        .iter()
        .map(|&k| Mutex::new(tasks[k].take().map(|t| (k, t))))
        .collect();
    let cursors: Vec<Cursor> = (0..threads)
        .map(|s| Cursor::new(bounds[s], bounds[s + 1]))
        .collect();
    let done: Mutex<Vec<(usize, R)>> = Mutex::new(Vec::with_capacity(n));
    // Segments are numbered from the thread that opens the region, as
    // rayon's own splitting gives the calling thread the first half: passes
    // split either way (FIRE's, this module's) then agree on who owns which
    // disks.
    let worker = |caller: usize| {
        let own = (rayon::current_thread_index().unwrap_or(0) + threads - caller) % threads;
        let mut mine = Vec::new();
        loop {
            // Own segment from the front, then the back of the fullest.
            let slot = cursors[own].take(true).or_else(|| {
                let fullest = (0..threads).max_by_key(|&s| cursors[s].left())?;
                cursors[fullest].take(false)
            });
            let Some(slot) = slot else {
                // Nothing left anywhere (a racing thread may have emptied
                // the fullest segment between the look and the take).
                if cursors.iter().all(|c| c.left() == 0) {
                    break;
                }
                continue;
            };
            // Every slot is taken once (the cursors hand each index out
            // once), so the lock is uncontended and never held while a task
            // runs.
            let taken = slots[slot].lock().ok().and_then(|mut e| e.take());
            if let Some((k, task)) = taken {
                mine.push((k, run(task)));
            }
        }
        if let Ok(mut d) = done.lock() {
            d.append(&mut mine);
        }
    };
    // Called from outside the pool, each region may open on another pool
    // thread: number from thread 0 then, so the owners stay put.
    let caller = rayon::current_thread_index().map_or(0, |i| i % threads);
    rayon::scope(|s| {
        for _ in 1..threads {
            s.spawn(move |_| worker(caller));
        }
        worker(caller);
    });
    let mut results: Vec<Option<R>> = (0..n).map(|_| None).collect();
    for (k, r) in done.into_inner().unwrap_or_default() {
        results[k] = Some(r);
    }
    debug_assert!(results.iter().all(Option::is_some), "a task did not run");
    results.into_iter().flatten().collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Every task runs exactly once and the results come back in task
        /// order, on any pool.
        #[test]
        fn every_task_once_in_order(costs in prop::collection::vec(1usize..50, 0..80), threads in 1usize..5) {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let runs = std::sync::atomic::AtomicUsize::new(0);
            let out = pool.install(|| {
                run_segmented(costs.clone().into_iter().enumerate().collect(), |t| t.1, |(k, c)| {
                    runs.fetch_add(1, Ordering::Relaxed);
                    (k, c * 3)
                })
            });
            prop_assert_eq!(runs.load(Ordering::Relaxed), costs.len());
            let expect: Vec<(usize, usize)> = costs.iter().enumerate().map(|(k, c)| (k, c * 3)).collect();
            prop_assert_eq!(out, expect);
        }

        /// Segments are contiguous, cover every task, and no segment's cost
        /// exceeds its share by more than the costliest task.
        #[test]
        fn segments_balance_cost(costs in prop::collection::vec(0usize..100, 0..60), parts in 1usize..5) {
            let b = segment_bounds(&costs, parts);
            prop_assert_eq!(b.len(), parts + 1);
            prop_assert_eq!(b[0], 0);
            prop_assert_eq!(b[parts], costs.len());
            prop_assert!(b.windows(2).all(|w| w[0] <= w[1]));
            let total: usize = costs.iter().sum();
            let max = costs.iter().copied().max().unwrap_or(0);
            for s in 0..parts {
                let c: usize = costs[b[s]..b[s + 1]].iter().sum();
                prop_assert!(c <= total / parts + max + 1, "segment {} cost {} of {}", s, c, total);
            }
        }
    }
}
