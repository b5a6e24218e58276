//! The headline numbers of one run, as pooled by a sweep.

use serde::{Deserialize, Serialize};

use forcestat::tanh_fit::TanhFit;

use crate::analysis::paper::PaperNumbers;
use crate::analysis::pipeline::{CrossStateFits, RunAnalysis};
use crate::store::Snapshot;

/// The strain ranges of the extra tanh fits (analysis only): the paper does
/// not state the range its fits cover, and γ₀ depends on it.
pub const FIT_RANGES: [f64; 2] = [0.015, 0.02];

/// The fitted and measured numbers of a run that a sweep compares; a
/// number that could not be had (a failed or undetermined fit) is NaN,
/// `null` in JSON. Every fit and mean uses the jammed states only.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunNumbers {
    /// (m, γ₀) of τ/p = m tanh(γ/γ₀) and (m, n) of a_b = m tanh(nγ) (joint
    /// fits) over every jammed state (in JSON at the top level: `m`,
    /// `gamma0`, `ab_m`, `ab_n`).
    #[serde(flatten)]
    pub fits: RangeNumbers,
    /// Mean a_t/a_n over the saturated states (γ ≥ 0.01).
    #[serde(with = "nan_as_null")]
    pub at_over_an: f64,
    /// Joint-fit δ at saturation (mean over γ ≥ 0.01, fits at the bound
    /// left out).
    #[serde(with = "nan_as_null")]
    pub delta: f64,
    /// Largest |principal-axis rotation| over γ ≥ 0.005, degrees.
    #[serde(with = "nan_as_null")]
    pub axis_rotation_deg: f64,
    /// Pressure of the compressed state (γ = 0).
    #[serde(with = "nan_as_null")]
    pub p0: f64,
    /// Pressure of the last state.
    #[serde(with = "nan_as_null")]
    pub p_end: f64,
    /// γ of the last state before the first unjammed one
    /// ([`crate::jamming::is_jammed`]); the last γ if none unjammed.
    #[serde(with = "nan_as_null")]
    pub jammed_to_gamma: f64,
    /// Distance from the paper ([`crate::paper::distance`]).
    #[serde(with = "nan_as_null")]
    pub paper_distance: f64,
    /// (m, γ₀) of τ/p and (m, n) of a_b fitted over γ ≤ each of
    /// [`FIT_RANGES`].
    pub ranges: [RangeNumbers; 2],
    /// Relaxation iterations of the whole protocol (compression steps,
    /// undone ones included, and shear states).
    pub iterations: u64,
}

/// The tanh fits of one strain range: τ/p = m tanh(γ/γ₀) and
/// a_b = m tanh(nγ).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RangeNumbers {
    /// τ/p: m.
    #[serde(with = "nan_as_null")]
    pub m: f64,
    /// τ/p: γ₀.
    #[serde(with = "nan_as_null")]
    pub gamma0: f64,
    /// a_b: m.
    #[serde(with = "nan_as_null")]
    pub ab_m: f64,
    /// a_b: n.
    #[serde(with = "nan_as_null")]
    pub ab_n: f64,
}

impl RangeNumbers {
    fn of(stress_ratio: Option<TanhFit>, ab: Option<TanhFit>) -> RangeNumbers {
        let (m, gamma0) = stress_ratio.map_or((f64::NAN, f64::NAN), |f| (f.m, f.gamma0));
        let (ab_m, ab_n) = ab.map_or((f64::NAN, f64::NAN), |f| (f.m, f.rate));
        RangeNumbers {
            m,
            gamma0,
            ab_m,
            ab_n,
        }
    }
}

impl RunNumbers {
    /// The numbers of an analysed run whose last stored state is `last`.
    pub fn of(a: &RunAnalysis, last: &Snapshot) -> RunNumbers {
        let s = crate::analysis::tables::summary(a);
        let all = RangeNumbers::of(s.stress_ratio_fit, s.ab_fit);
        let p0 = a.states.first().map_or(f64::NAN, |s| s.pressure);
        let jammed_to_gamma = match s.jammed_states {
            0 => f64::NAN,
            k => a.states[k - 1].gamma,
        };
        let compression: u64 = last
            .compression
            .log
            .iter()
            .map(|r| r.iterations as u64)
            .sum();
        let shear: u64 = last.shear_log.iter().map(|r| r.iterations as u64).sum();
        let paper_distance = crate::analysis::paper::distance(&PaperNumbers {
            m: all.m,
            gamma0: all.gamma0,
            ab_m: all.ab_m,
            ab_n: all.ab_n,
            at_over_an: s.at_over_an_saturated,
            delta: s.delta_saturated,
        });
        RunNumbers {
            fits: all,
            at_over_an: s.at_over_an_saturated,
            delta: s.delta_saturated,
            axis_rotation_deg: s.max_axis_rotation_deg,
            p0,
            p_end: a.states.last().map_or(f64::NAN, |s| s.pressure),
            jammed_to_gamma,
            paper_distance,
            ranges: FIT_RANGES.map(|g| {
                let f = CrossStateFits::of(&a.states, g);
                RangeNumbers::of(f.stress_ratio, f.ab)
            }),
            iterations: compression + shear,
        }
    }

    /// Column names, in the order of [`RunNumbers::values`].
    pub const COLUMNS: [&'static str; 20] = [
        "m",
        "gamma0",
        "ab_m",
        "ab_n",
        "at_over_an",
        "delta",
        "axis_rotation_deg",
        "p0",
        "p_end",
        "jammed_to_gamma",
        "paper_distance",
        "m_g015",
        "gamma0_g015",
        "ab_m_g015",
        "ab_n_g015",
        "m_g020",
        "gamma0_g020",
        "ab_m_g020",
        "ab_n_g020",
        "iterations",
    ];

    /// The numbers as floats, in the order of [`RunNumbers::COLUMNS`]
    /// (`iterations` last).
    pub fn values(&self) -> [f64; 20] {
        let [r1, r2] = self.ranges;
        [
            self.fits.m,
            self.fits.gamma0,
            self.fits.ab_m,
            self.fits.ab_n,
            self.at_over_an,
            self.delta,
            self.axis_rotation_deg,
            self.p0,
            self.p_end,
            self.jammed_to_gamma,
            self.paper_distance,
            r1.m,
            r1.gamma0,
            r1.ab_m,
            r1.ab_n,
            r2.m,
            r2.gamma0,
            r2.ab_m,
            r2.ab_n,
            self.iterations as f64,
        ]
    }
}

/// JSON has no NaN: NaN is written as `null` and read back from it.
mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_nan() {
            s.serialize_none()
        } else {
            s.serialize_f64(*v)
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}
