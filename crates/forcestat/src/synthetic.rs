//! Seeded synthetic samples from the model distributions, for tests,
//! benchmarks and for users who want to validate a pipeline on data with
//! known parameters.
//!
//! Sampling is by inverse CDF on a tabulated CDF ([`CdfTable`]: Gauss–
//! Legendre cell masses, cubic Hermite interpolation), accurate to about
//! 1e-8 in probability, far below the sampling noise of any realistic
//! sample size.

use crate::stretched_exp::{CdfTable, StretchedExp};
use rand::Rng;

/// `n` independent draws from the stretched exponential `truth`.
///
/// ```
/// use rand::SeedableRng;
/// let p = forcestat::StretchedExp::new(0.0, 0.0, 0.5, 1.0).unwrap(); // exponential, mean 1
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
/// let f = forcestat::synthetic::sample_stretched_exp(&p, 40_000, &mut rng);
/// let m = f.iter().sum::<f64>() / f.len() as f64;
/// assert!((m - 1.0).abs() < 0.02); // 4 standard errors
/// ```
pub fn sample_stretched_exp<R: Rng + ?Sized>(
    truth: &StretchedExp,
    n: usize,
    rng: &mut R,
) -> Vec<f64> {
    let table = CdfTable::new(*truth, 1024);
    (0..n)
        .map(|_| table.quantile(rng.random::<f64>()))
        .collect()
}
