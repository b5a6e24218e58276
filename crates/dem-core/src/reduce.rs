//! Fixed-order parallel reductions.
//!
//! Floating-point sums depend on their order. These helpers split the index
//! range into chunks of a fixed size (independent of the thread count), sum
//! each chunk in index order and then the chunk sums in chunk order, so the
//! result is bit-identical on any rayon pool.

use std::ops::Range;

use rayon::prelude::*;

use crate::math::Real;

/// Indices per chunk of [`fixed_order_sum`].
pub const REDUCTION_CHUNK: usize = 4096;

/// Σ_{i < len} term(i) for K simultaneous sums, in a fixed order.
///
/// ```
/// let v: Vec<f64> = (0..10_000).map(|i| 1.0 / (1.0 + i as f64)).collect();
/// let [s, s2] = dem_core::reduce::fixed_order_sum(v.len(), |i| [v[i], v[i] * v[i]]);
/// let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
/// let [t, t2] = one.install(|| dem_core::reduce::fixed_order_sum(v.len(), |i| [v[i], v[i] * v[i]]));
/// assert_eq!((s.to_bits(), s2.to_bits()), (t.to_bits(), t2.to_bits()));
/// assert!((s - 9.787606036044348).abs() < 1e-12);
/// ```
pub fn fixed_order_sum<const K: usize>(
    len: usize,
    term: impl Fn(usize) -> [Real; K] + Sync + Send,
) -> [Real; K] {
    fixed_order_sum_max::<K, 0>(len, |i| (term(i), [])).0
}

/// Below this many disks (three blocks of the pair list) a pass runs on the
/// calling thread even in a larger pool: waking the workers for the four
/// short phases of an evaluation costs more than they save on so few disks
/// (docs/performance.md has the measurement). The tasks are the same
/// either way, so the results are too.
pub(crate) const PARALLEL_MIN_DISKS: usize = 3 * 1024;

/// Whether a pass over `disks` disks runs serially on the calling thread:
/// below [`PARALLEL_MIN_DISKS`], or in a pool of one thread.
#[inline]
pub(crate) fn runs_serially(disks: usize) -> bool {
    disks < PARALLEL_MIN_DISKS || rayon::current_num_threads() == 1
}

/// Whether a pass over `disks` disks is split between the threads of the
/// current pool: the rule of the force evaluation (at least three blocks of
/// 1 024 disks and more than one thread), so that the passes of a step
/// over the same disks split alike.
///
/// ```
/// let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
/// let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
/// assert!(!one.install(|| dem_core::reduce::splits(20_000)));
/// assert!(two.install(|| dem_core::reduce::splits(20_000)));
/// assert!(!two.install(|| dem_core::reduce::splits(2_000)));
/// ```
pub fn splits(disks: usize) -> bool {
    !runs_serially(disks)
}

/// K sums as [`fixed_order_sum`] (bit for bit: same chunks, same order)
/// and M maxima (0 for an empty range) in one pass over the range.
///
/// ```
/// let v: Vec<f64> = (0..10_000).map(|i| (i as f64).sin()).collect();
/// let ([s], [m]) = dem_core::reduce::fixed_order_sum_max(v.len(), |i| ([v[i]], [v[i].abs()]));
/// let [t] = dem_core::reduce::fixed_order_sum(v.len(), |i| [v[i]]);
/// assert_eq!(s.to_bits(), t.to_bits());
/// assert_eq!(m, v.iter().map(|x| x.abs()).fold(0.0, f64::max));
/// ```
pub fn fixed_order_sum_max<const K: usize, const M: usize>(
    len: usize,
    term: impl Fn(usize) -> ([Real; K], [Real; M]) + Sync + Send,
) -> ([Real; K], [Real; M]) {
    fixed_order_chunks(len, |range| {
        let (mut acc, mut max) = ([0.0; K], [0.0; M]);
        for i in range {
            let (t, u) = term(i);
            for k in 0..K {
                acc[k] += t[k];
            }
            for k in 0..M {
                max[k] = Real::max(max[k], u[k]);
            }
        }
        (acc, max)
    })
}

/// The reduction of [`fixed_order_sum_max`] with the chunks' partial sums
/// and maxima computed by `chunk`, for passes that compute a chunk their
/// own way (e.g. maxima in SIMD lanes). `chunk(range)` gets the chunks of
/// [`REDUCTION_CHUNK`] indices of `0..len`; the partials are combined in
/// chunk order (sums from 0, maxima from 0 with `f64::max`). So if `chunk`
/// sums its range in index order from 0, the sums are those of
/// [`fixed_order_sum_max`] bit for bit, on any pool.
///
/// ```
/// let v: Vec<f64> = (0..10_000).map(|i| (i as f64).cos()).collect();
/// let ([s], [m]) = dem_core::reduce::fixed_order_chunks(v.len(), |r| {
///     let s = v[r.clone()].iter().fold(0.0, |a, x| a + x);
///     ([s], [v[r].iter().fold(0.0, |a: f64, x| a.max(x.abs()))])
/// });
/// let ([t], [n]) = dem_core::reduce::fixed_order_sum_max(v.len(), |i| ([v[i]], [v[i].abs()]));
/// assert_eq!((s.to_bits(), m), (t.to_bits(), n));
/// ```
pub fn fixed_order_chunks<const K: usize, const M: usize>(
    len: usize,
    chunk: impl Fn(Range<usize>) -> ([Real; K], [Real; M]) + Sync + Send,
) -> ([Real; K], [Real; M]) {
    let chunk_of = |c: usize| chunk(c * REDUCTION_CHUNK..((c + 1) * REDUCTION_CHUNK).min(len));
    let chunks = len.div_ceil(REDUCTION_CHUNK);
    let partials: Vec<([Real; K], [Real; M])> = if !splits(len) || chunks < 2 {
        (0..chunks).map(chunk_of).collect()
    } else {
        // A contiguous run of chunks per thread, the first for the calling
        // thread, as the force evaluation's segments: each thread then
        // mostly reads the disks it evaluated (a cache line costs ≈ 165 ns
        // between the cores of the project's VM).
        let per_thread = (chunks / rayon::current_num_threads()).max(1);
        (0..chunks)
            .into_par_iter()
            .with_min_len(per_thread)
            .map(chunk_of)
            .collect()
    };
    let (mut total, mut max) = ([0.0; K], [0.0; M]);
    for (p, m) in partials {
        for k in 0..K {
            total[k] += p[k];
        }
        for k in 0..M {
            max[k] = Real::max(max[k], m[k]);
        }
    }
    (total, max)
}

/// max_{i < len} term(i) (0 for an empty range); order does not matter for
/// a maximum, so this is deterministic on any pool.
pub fn max_of(len: usize, term: impl Fn(usize) -> Real + Sync + Send) -> Real {
    fixed_order_sum_max::<0, 1>(len, |i| ([], [term(i)])).1[0]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The chunked reduction gives the bits of one sequential sum per chunk,
    /// the chunks added in order, on pools of one to three threads and for
    /// lengths around the chunk size and the splitting threshold.
    #[test]
    fn chunks_reduce_alike_on_any_pool() {
        let term = |i: usize| ((i as Real) * 0.618).sin() * (1.0 + (i % 7) as Real);
        for len in [
            0usize, 1, 3071, 3072, 4095, 4096, 4097, 8193, 12_288, 20_000, 33_333,
        ] {
            let mut expect = (0.0, 0.0);
            for c in 0..len.div_ceil(REDUCTION_CHUNK) {
                let range = c * REDUCTION_CHUNK..((c + 1) * REDUCTION_CHUNK).min(len);
                expect.0 += range.clone().fold(0.0, |a, i| a + term(i));
                expect.1 = range.fold(expect.1, |m: Real, i| m.max(term(i).abs()));
            }
            for threads in 1..=3 {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let ([s], [m]) = pool.install(|| {
                    fixed_order_chunks(len, |r| {
                        let s = r.clone().fold(0.0, |a, i| a + term(i));
                        ([s], [r.fold(0.0, |m: Real, i| m.max(term(i).abs()))])
                    })
                });
                assert_eq!(
                    (s.to_bits(), m.to_bits()),
                    (expect.0.to_bits(), expect.1.to_bits()),
                    "{len} disks, {threads} threads"
                );
            }
        }
    }
}
