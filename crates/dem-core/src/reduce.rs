//! Fixed-order parallel reductions.
//!
//! Floating-point sums depend on their order. These helpers split the index
//! range into chunks of a fixed size (independent of the thread count), sum
//! each chunk in index order and then the chunk sums in chunk order, so the
//! result is bit-identical on any rayon pool.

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
    let chunk_sum = |c: usize| {
        let mut acc = [0.0; K];
        for i in c * REDUCTION_CHUNK..((c + 1) * REDUCTION_CHUNK).min(len) {
            let t = term(i);
            for k in 0..K {
                acc[k] += t[k];
            }
        }
        acc
    };
    let chunks = len.div_ceil(REDUCTION_CHUNK);
    // Small ranges stay on this thread: waking workers costs more than the sum.
    let partials: Vec<[Real; K]> = if rayon::current_num_threads() == 1 || chunks < 4 {
        (0..chunks).map(chunk_sum).collect()
    } else {
        (0..chunks).into_par_iter().map(chunk_sum).collect()
    };
    let mut total = [0.0; K];
    for p in partials {
        for k in 0..K {
            total[k] += p[k];
        }
    }
    total
}

/// max_{i < len} term(i) (0 for an empty range); order does not matter for
/// a maximum, so this is deterministic on any pool.
pub fn max_of(len: usize, term: impl Fn(usize) -> Real + Sync + Send) -> Real {
    if rayon::current_num_threads() == 1 || len < 4 * REDUCTION_CHUNK {
        (0..len).map(term).fold(0.0, Real::max)
    } else {
        (0..len)
            .into_par_iter()
            .with_min_len(REDUCTION_CHUNK)
            .map(term)
            .reduce(|| 0.0, Real::max)
    }
}
