//! Histograms with multinomial error bars: `P(f_n)`, `P(f̃_t)`, `P(α)` and
//! the joint `P(f_n, α)` with its conditional `P(f_n|α)`.
//!
//! With `N` samples and `n_k` counts in bin `k` of width `Δ_k`, the density
//! estimate is `P̂_k = n_k/(N Δ_k)` and the counts are multinomial, so
//!
//! `σ(P̂_k) = √(n_k (1 − n_k/N)) / (N Δ_k)`.
//!
//! These errors assume independent contacts; force chains correlate
//! contacts, so the true scatter is larger.
//!
//! Angles are folded to `[0, π)`, but `P(α)` and `P(f_n, α)` are normalised
//! over the full circle `[0, 2π)` as in the paper, which is the factor `1/2`
//! in their densities.

use crate::error::{ForcestatError, Result};
use crate::sample::fold_angle;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// How to bin a force axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Binning {
    /// `bins` equal-width bins on `[min, max]`.
    Linear {
        /// Lower edge.
        min: f64,
        /// Upper edge (values equal to it fall into the last bin).
        max: f64,
        /// Number of bins (≥ 1).
        bins: usize,
    },
    /// `bins` bins equal in `ln f` on `[min, max]`, `0 < min < max`.
    Logarithmic {
        /// Lower edge (> 0).
        min: f64,
        /// Upper edge.
        max: f64,
        /// Number of bins (≥ 1).
        bins: usize,
    },
}

impl Binning {
    /// Bin edges (length `bins + 1`), validated.
    pub fn edges(&self) -> Result<Vec<f64>> {
        let (min, max, bins, log) = match *self {
            Binning::Linear { min, max, bins } => (min, max, bins, false),
            Binning::Logarithmic { min, max, bins } => (min, max, bins, true),
        };
        if bins == 0 {
            return Err(ForcestatError::InvalidParameter {
                name: "bins",
                value: 0.0,
                reason: "need at least one bin",
            });
        }
        if !(min.is_finite() && max.is_finite() && min < max) {
            return Err(ForcestatError::InvalidParameter {
                name: "max",
                value: max,
                reason: "need finite min < max",
            });
        }
        if log && min <= 0.0 {
            return Err(ForcestatError::InvalidParameter {
                name: "min",
                value: min,
                reason: "logarithmic binning needs min > 0",
            });
        }
        Ok((0..=bins)
            .map(|k| {
                let t = k as f64 / bins as f64;
                // Exact end points: exp(ln x) need not round-trip.
                if k == bins {
                    max
                } else if k == 0 {
                    min
                } else if log {
                    (min.ln() + t * (max.ln() - min.ln())).exp()
                } else {
                    min + t * (max - min)
                }
            })
            .collect())
    }

    /// Linear binning from 0 to the largest value (so every non-negative
    /// sample is inside and the histogram integrates to 1).
    pub fn linear_to_max(values: &[f64], bins: usize) -> Result<Self> {
        let max = values.iter().cloned().fold(0.0, f64::max);
        Ok(Binning::Linear {
            min: 0.0,
            max: if max > 0.0 { max } else { 1.0 },
            bins,
        })
    }

    fn is_log(&self) -> bool {
        matches!(self, Binning::Logarithmic { .. })
    }
}

/// A one-dimensional density histogram.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Histogram {
    /// Bin edges, length `bins + 1`.
    pub edges: Vec<f64>,
    /// Bin centres (geometric mean of the edges for logarithmic binning).
    pub centers: Vec<f64>,
    /// Counts per bin.
    pub counts: Vec<u64>,
    /// Density `n_k/(N Δ_k)`, with `N` all samples including those outside the range.
    pub density: Vec<f64>,
    /// Multinomial standard deviation of `density`.
    pub sigma: Vec<f64>,
    /// Number of samples `N`.
    pub total: usize,
    /// Samples below the first edge.
    pub below: usize,
    /// Samples above the last edge.
    pub above: usize,
}

impl Histogram {
    /// `Σ_k density_k Δ_k`, the fraction of samples inside the range.
    pub fn integral(&self) -> f64 {
        self.density
            .iter()
            .zip(self.edges.windows(2))
            .map(|(d, e)| d * (e[1] - e[0]))
            .sum()
    }
}

/// Index of the bin holding `x` (last bin closed), or `Err(below?)`.
fn bin_index(edges: &[f64], x: f64) -> std::result::Result<usize, bool> {
    let n = edges.len() - 1;
    if x.is_nan() || x < edges[0] {
        return Err(true);
    }
    if x > edges[n] {
        return Err(false);
    }
    // Number of edges ≤ x, minus one; the top edge belongs to the last bin.
    let k = edges.partition_point(|&e| e <= x);
    Ok((k.max(1) - 1).min(n - 1))
}

/// Multinomial standard deviation of a density estimate `n/(N Δ)`.
///
/// ```
/// let s = forcestat::histogram::multinomial_sigma(25, 100, 0.5);
/// assert!((s - (25.0f64 * 0.75).sqrt() / 50.0).abs() < 1e-15);
/// ```
pub fn multinomial_sigma(count: u64, total: usize, width: f64) -> f64 {
    if total == 0 {
        return 0.0;
    }
    let n = count as f64;
    let nt = total as f64;
    (n * (1.0 - n / nt)).max(0.0).sqrt() / (nt * width)
}

/// Density histogram of `values` with multinomial errors.
///
/// ```
/// use forcestat::histogram::{histogram, Binning};
/// let h = histogram(&[0.1, 0.2, 0.7, 1.0], &Binning::Linear { min: 0.0, max: 1.0, bins: 2 }).unwrap();
/// assert_eq!(h.counts, vec![2, 2]);
/// assert!((h.density[0] - 1.0).abs() < 1e-15);
/// assert!((h.integral() - 1.0).abs() < 1e-15);
/// ```
pub fn histogram(values: &[f64], binning: &Binning) -> Result<Histogram> {
    let edges = binning.edges()?;
    let nb = edges.len() - 1;
    let mut counts = vec![0u64; nb];
    let (mut below, mut above) = (0, 0);
    for &x in values {
        match bin_index(&edges, x) {
            Ok(k) => counts[k] += 1,
            Err(true) => below += 1,
            Err(false) => above += 1,
        }
    }
    let total = values.len();
    let mut density = Vec::with_capacity(nb);
    let mut sigma = Vec::with_capacity(nb);
    let mut centers = Vec::with_capacity(nb);
    for k in 0..nb {
        let w = edges[k + 1] - edges[k];
        density.push(if total > 0 {
            counts[k] as f64 / (total as f64 * w)
        } else {
            0.0
        });
        sigma.push(multinomial_sigma(counts[k], total, w));
        centers.push(if binning.is_log() {
            (edges[k] * edges[k + 1]).sqrt()
        } else {
            0.5 * (edges[k] + edges[k + 1])
        });
    }
    Ok(Histogram {
        edges,
        centers,
        counts,
        density,
        sigma,
        total,
        below,
        above,
    })
}

/// Angular bins on the folded circle `[0, π)`.
///
/// Bin `k` covers `[offset + kπ/bins, offset + (k+1)π/bins)` modulo `π`.
/// To put the bin edges symmetric about the compression axis `θ_σ`, use
/// `offset = θ_σ − π/(2·bins)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AngularBinning {
    /// Number of bins on `[0, π)`. Default 12 (15° each, as in the paper).
    pub bins: usize,
    /// Angle of the first edge, radians. Default 0.
    pub offset: f64,
}

impl Default for AngularBinning {
    fn default() -> Self {
        Self {
            bins: 12,
            offset: 0.0,
        }
    }
}

impl AngularBinning {
    /// Validates the binning.
    pub fn validate(&self) -> Result<()> {
        if self.bins == 0 {
            return Err(ForcestatError::InvalidParameter {
                name: "bins",
                value: 0.0,
                reason: "need at least one angular bin",
            });
        }
        if !self.offset.is_finite() {
            return Err(ForcestatError::InvalidParameter {
                name: "offset",
                value: self.offset,
                reason: "must be finite",
            });
        }
        Ok(())
    }

    /// Bin width `π/bins`.
    pub fn width(&self) -> f64 {
        PI / self.bins as f64
    }

    /// Bin index of an orientation (any range).
    pub fn bin_of(&self, alpha: f64) -> usize {
        let t = fold_angle(alpha - self.offset) / self.width();
        (t as usize).min(self.bins - 1)
    }

    /// Lower edge of bin `k` (may exceed π when `offset > 0`; read modulo π).
    pub fn lower_edge(&self, k: usize) -> f64 {
        self.offset + k as f64 * self.width()
    }

    /// Centre of bin `k`, folded into `[0, π)`.
    pub fn center(&self, k: usize) -> f64 {
        fold_angle(self.offset + (k as f64 + 0.5) * self.width())
    }
}

/// Orientations have no "out of range": a non-finite one (which would
/// silently land in bin 0) is an error.
fn check_angles(alpha: &[f64]) -> Result<()> {
    match alpha.iter().position(|a| !a.is_finite()) {
        Some(index) => Err(ForcestatError::InvalidContact {
            index,
            field: "alpha",
            value: alpha[index],
            reason: "not finite",
        }),
        None => Ok(()),
    }
}

/// Orientation histogram `P(α)`, normalised over the full circle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AngleHistogram {
    /// The binning used.
    pub binning: AngularBinning,
    /// Bin centres (folded into `[0, π)`).
    pub centers: Vec<f64>,
    /// Counts per bin.
    pub counts: Vec<u64>,
    /// `P(α_k) = n_k/(N Δα)/2`, normalised so `∫_0^{2π} P dα = 1` (the paper's
    /// convention; isotropic value `1/(2π)`).
    pub density: Vec<f64>,
    /// Multinomial standard deviation of `density`.
    pub sigma: Vec<f64>,
    /// Number of samples.
    pub total: usize,
}

/// `P(α)` of folded orientations with multinomial errors.
///
/// ```
/// use forcestat::histogram::{angle_histogram, AngularBinning};
/// let a: Vec<f64> = (0..1200).map(|i| i as f64 * std::f64::consts::PI / 1200.0).collect();
/// let h = angle_histogram(&a, &AngularBinning::default()).unwrap();
/// assert!(h.counts.iter().all(|&c| c == 100));
/// assert!((h.density[0] - 1.0 / (2.0 * std::f64::consts::PI)).abs() < 1e-12);
/// ```
pub fn angle_histogram(alpha: &[f64], binning: &AngularBinning) -> Result<AngleHistogram> {
    binning.validate()?;
    check_angles(alpha)?;
    let nb = binning.bins;
    let mut counts = vec![0u64; nb];
    for &a in alpha {
        counts[binning.bin_of(a)] += 1;
    }
    let total = alpha.len();
    let w = binning.width();
    let density = counts
        .iter()
        .map(|&c| {
            if total > 0 {
                0.5 * c as f64 / (total as f64 * w)
            } else {
                0.0
            }
        })
        .collect();
    let sigma = counts
        .iter()
        .map(|&c| 0.5 * multinomial_sigma(c, total, w))
        .collect();
    Ok(AngleHistogram {
        binning: *binning,
        centers: (0..nb).map(|k| binning.center(k)).collect(),
        counts,
        density,
        sigma,
        total,
    })
}

/// Joint histogram `P(f, α)` and the conditional `P(f|α) = P(f, α)/P(α)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointHistogram {
    /// Angular binning.
    pub angular: AngularBinning,
    /// Force bin edges.
    pub f_edges: Vec<f64>,
    /// Force bin centres.
    pub f_centers: Vec<f64>,
    /// `counts[k][m]`: angular bin `k`, force bin `m`.
    pub counts: Vec<Vec<u64>>,
    /// `P(f_m, α_k) = n_km/(N Δf_m Δα)/2`, normalised over `[0, 2π) × f`.
    pub joint: Vec<Vec<f64>>,
    /// Multinomial σ of `joint`.
    pub joint_sigma: Vec<Vec<f64>>,
    /// `P(f_m|α_k) = n_km/(N_k Δf_m)`; each row integrates to the in-range fraction of its bin.
    pub conditional: Vec<Vec<f64>>,
    /// Multinomial σ of `conditional` (multinomial within the angular bin).
    pub conditional_sigma: Vec<Vec<f64>>,
    /// Samples per angular bin `N_k`.
    pub per_bin: Vec<usize>,
    /// Total number of samples `N`.
    pub total: usize,
}

/// Builds the joint and conditional histograms of forces `f` and
/// orientations `alpha`.
pub fn joint_histogram(
    f: &[f64],
    alpha: &[f64],
    f_binning: &Binning,
    angular: &AngularBinning,
) -> Result<JointHistogram> {
    angular.validate()?;
    if f.len() != alpha.len() {
        return Err(ForcestatError::LengthMismatch {
            field: "alpha",
            expected: f.len(),
            got: alpha.len(),
        });
    }
    check_angles(alpha)?;
    let edges = f_binning.edges()?;
    let nf = edges.len() - 1;
    let na = angular.bins;
    let mut counts = vec![vec![0u64; nf]; na];
    let mut per_bin = vec![0usize; na];
    for (&x, &a) in f.iter().zip(alpha) {
        let k = angular.bin_of(a);
        per_bin[k] += 1;
        if let Ok(m) = bin_index(&edges, x) {
            counts[k][m] += 1;
        }
    }
    let total = f.len();
    let da = angular.width();
    let mut joint = vec![vec![0.0; nf]; na];
    let mut joint_sigma = vec![vec![0.0; nf]; na];
    let mut conditional = vec![vec![0.0; nf]; na];
    let mut conditional_sigma = vec![vec![0.0; nf]; na];
    for k in 0..na {
        for m in 0..nf {
            let df = edges[m + 1] - edges[m];
            let c = counts[k][m];
            if total > 0 {
                joint[k][m] = 0.5 * c as f64 / (total as f64 * df * da);
                joint_sigma[k][m] = 0.5 * multinomial_sigma(c, total, df * da);
            }
            if per_bin[k] > 0 {
                conditional[k][m] = c as f64 / (per_bin[k] as f64 * df);
                conditional_sigma[k][m] = multinomial_sigma(c, per_bin[k], df);
            }
        }
    }
    let f_centers = if f_binning.is_log() {
        edges.windows(2).map(|e| (e[0] * e[1]).sqrt()).collect()
    } else {
        edges.windows(2).map(|e| 0.5 * (e[0] + e[1])).collect()
    };
    Ok(JointHistogram {
        angular: *angular,
        f_edges: edges,
        f_centers,
        counts,
        joint,
        joint_sigma,
        conditional,
        conditional_sigma,
        per_bin,
        total,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn samples(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let f = (0..n).map(|_| -rng.random::<f64>().ln()).collect();
        let a = (0..n).map(|_| rng.random::<f64>() * PI).collect();
        (f, a)
    }

    #[test]
    fn linear_and_log_histograms_integrate_to_one() {
        let (f, _) = samples(5000, 1);
        let h = histogram(&f, &Binning::linear_to_max(&f, 37).unwrap()).unwrap();
        assert_eq!(h.counts.iter().sum::<u64>(), 5000);
        assert!((h.integral() - 1.0).abs() < 1e-12);
        let min = f.iter().cloned().fold(f64::INFINITY, f64::min);
        let max = f.iter().cloned().fold(0.0, f64::max);
        let hl = histogram(&f, &Binning::Logarithmic { min, max, bins: 25 }).unwrap();
        assert_eq!(hl.below + hl.above, 0);
        assert!((hl.integral() - 1.0).abs() < 1e-12);
        // Geometric-mean centres for log bins.
        assert!((hl.centers[3] - (hl.edges[3] * hl.edges[4]).sqrt()).abs() < 1e-14);
    }

    #[test]
    fn out_of_range_samples_are_counted_not_binned() {
        let h = histogram(
            &[-1.0, 0.5, 2.0, f64::NAN],
            &Binning::Linear {
                min: 0.0,
                max: 1.0,
                bins: 4,
            },
        )
        .unwrap();
        assert_eq!((h.below, h.above), (2, 1));
        assert!((h.integral() - 0.25).abs() < 1e-15);
    }

    #[test]
    fn multinomial_sigma_matches_brute_force_scatter() {
        // Repeat the experiment many times; the empirical sd of the density
        // estimate must match the formula within sampling error.
        let bin = Binning::Linear {
            min: 0.0,
            max: 3.0,
            bins: 6,
        };
        let reps = 400;
        let n = 500;
        let mut dens = vec![vec![]; 6];
        for r in 0..reps {
            let (f, _) = samples(n, 100 + r);
            let h = histogram(&f, &bin).unwrap();
            for k in 0..6 {
                dens[k].push(h.density[k]);
            }
        }
        for k in 0..6 {
            let p = (-(k as f64) * 0.5).exp() - (-(k as f64 + 1.0) * 0.5).exp();
            let formula = (n as f64 * p * (1.0 - p)).sqrt() / (n as f64 * 0.5);
            let m = dens[k].iter().sum::<f64>() / reps as f64;
            let sd =
                (dens[k].iter().map(|d| (d - m).powi(2)).sum::<f64>() / (reps - 1) as f64).sqrt();
            // Relative sampling error of an sd from 400 reps is ~3.5%; allow 4σ.
            assert!(
                (sd / formula - 1.0).abs() < 0.15,
                "bin {k}: {sd} vs {formula}"
            );
        }
    }

    #[test]
    fn joint_conditional_equals_joint_over_marginal() {
        let (f, a) = samples(6000, 7);
        let bin = Binning::linear_to_max(&f, 30).unwrap();
        let ang = AngularBinning {
            bins: 12,
            offset: 0.1,
        };
        let j = joint_histogram(&f, &a, &bin, &ang).unwrap();
        let pa = angle_histogram(&a, &ang).unwrap();
        let mut total = 0.0;
        for k in 0..12 {
            assert_eq!(pa.counts[k] as usize, j.per_bin[k]);
            let mut row = 0.0;
            for m in 0..30 {
                let df = j.f_edges[m + 1] - j.f_edges[m];
                total += j.joint[k][m] * df * ang.width();
                row += j.conditional[k][m] * df;
                assert!((j.conditional[k][m] - j.joint[k][m] / pa.density[k]).abs() < 1e-12);
            }
            assert!((row - 1.0).abs() < 1e-12);
        }
        // Folded to [0, π): the joint integrates to 1/2 there, 1 over the full circle.
        assert!((2.0 * total - 1.0).abs() < 1e-12);
    }

    #[test]
    fn angle_bins_wrap_modulo_pi() {
        let b = AngularBinning {
            bins: 12,
            offset: -PI / 24.0,
        };
        assert_eq!(b.bin_of(0.0), 0);
        assert_eq!(b.bin_of(PI - 0.01), 0);
        assert_eq!(b.bin_of(PI / 24.0 + 1e-9), 1);
        assert_eq!(b.bin_of(-0.01 + 2.0 * PI), 0);
    }
}
