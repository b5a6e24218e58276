//! Seeded synthetic samples from the model distributions, for tests,
//! benchmarks and for users who want to validate a pipeline on data with
//! known parameters.
//!
//! Sampling is by inverse CDF on a tabulated CDF ([`CdfTable`]: Gauss–
//! Legendre cell masses, cubic Hermite interpolation), accurate to about
//! 1e-8 in probability, far below the sampling noise of any realistic
//! sample size.
//!
//! The generators take any `rand::Rng` of **rand 0.9** (the version this
//! crate is built against; an RNG of rand 0.8 does not implement that
//! trait). For portable, seeded streams use `rand_chacha` 0.9
//! (`ChaCha8Rng::seed_from_u64`), as the examples do; forcestat re-exports
//! the version it uses as [`crate::rand`].

use crate::stretched_exp::{CdfTable, StretchedExp};
use rand::Rng;

/// `n` independent draws from the stretched exponential `truth`.
///
/// ```
/// use rand::SeedableRng;
/// let p = forcestat::stretched_exp::StretchedExp::new(0.0, 0.0, 0.5, 1.0).unwrap(); // exponential, mean 1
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

/// Angular sub-bins of the joint sampler on `[0, π)` (0.5° each).
const JOINT_SUB_BINS: usize = 360;

/// `n` independent draws `(f, α)` from the joint model, `α ∈ [0, π)`.
///
/// `α` is drawn from the model's `P(α)` (piecewise constant on 0.5°
/// sub-bins, exact masses), then `f` from `P(f|α)` with `b` at the
/// sub-bin centre; the resulting smoothing of `b(α)` changes `a_b` by a
/// relative `~10⁻⁵`.
pub fn sample_joint<R: Rng + ?Sized>(
    params: &crate::joint::JointParams,
    n: usize,
    rng: &mut R,
) -> crate::Result<(Vec<f64>, Vec<f64>)> {
    params.validate()?;
    let width = std::f64::consts::PI / JOINT_SUB_BINS as f64;
    let mut tables = Vec::with_capacity(JOINT_SUB_BINS);
    let mut cum = Vec::with_capacity(JOINT_SUB_BINS);
    let mut total = 0.0;
    for k in 0..JOINT_SUB_BINS {
        let c = params.conditional((k as f64 + 0.5) * width);
        total += c.norm();
        cum.push(total);
        tables.push(CdfTable::new(c, 256));
    }
    let mut f = Vec::with_capacity(n);
    let mut alpha = Vec::with_capacity(n);
    for _ in 0..n {
        let u = rng.random::<f64>() * total;
        let k = cum.partition_point(|&c| c <= u).min(JOINT_SUB_BINS - 1);
        alpha.push((k as f64 + rng.random::<f64>()) * width);
        f.push(tables[k].quantile(rng.random::<f64>()));
    }
    Ok((f, alpha))
}
