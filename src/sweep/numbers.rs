//! The headline numbers of one run, as pooled by a sweep.

use serde::{Deserialize, Serialize};

use crate::analysis::RunAnalysis;
use crate::store::Snapshot;

/// A state counts as jammed while its pressure is at least this fraction of
/// the compressed state's and its coordination without rattlers at least
/// d + 1 = 3 (the isostatic bound of frictional disks).
pub const JAMMED_PRESSURE_FRACTION: f64 = 1e-3;

/// The fitted and measured numbers of a run that a sweep compares; a
/// number that could not be had (a failed fit) is NaN, `null` in JSON.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunNumbers {
    /// τ/p = m tanh(γ/γ₀): m.
    #[serde(with = "nan_as_null")]
    pub m: f64,
    /// τ/p = m tanh(γ/γ₀): γ₀.
    #[serde(with = "nan_as_null")]
    pub gamma0: f64,
    /// a_b = m tanh(nγ) (joint fits): m.
    #[serde(with = "nan_as_null")]
    pub ab_m: f64,
    /// a_b = m tanh(nγ): n.
    #[serde(with = "nan_as_null")]
    pub ab_n: f64,
    /// Mean a_t/a_n over the saturated states (γ ≥ 0.01).
    #[serde(with = "nan_as_null")]
    pub at_over_an: f64,
    /// Joint-fit δ at saturation (mean over γ ≥ 0.01).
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
    /// γ of the last state before the first unjammed one (see
    /// [`JAMMED_PRESSURE_FRACTION`]); the last γ if none unjammed.
    #[serde(with = "nan_as_null")]
    pub jammed_to_gamma: f64,
    /// Relaxation iterations of the whole protocol (compression steps,
    /// undone ones included, and shear states).
    pub iterations: u64,
}

impl RunNumbers {
    /// The numbers of an analysed run whose last stored state is `last`.
    pub fn of(a: &RunAnalysis, last: &Snapshot) -> RunNumbers {
        let s = crate::tables::summary(a);
        let (m, gamma0) = s
            .stress_ratio_fit
            .map_or((f64::NAN, f64::NAN), |f| (f.m, f.gamma0));
        let (ab_m, ab_n) = s.ab_fit.map_or((f64::NAN, f64::NAN), |f| (f.m, f.rate));
        let p0 = a.states.first().map_or(f64::NAN, |s| s.pressure);
        let jammed = |st: &crate::StateAnalysis| {
            st.pressure >= JAMMED_PRESSURE_FRACTION * p0 && st.z_without_rattlers >= 3.0
        };
        let jammed_to_gamma = match a.states.iter().position(|st| !jammed(st)) {
            Some(0) => f64::NAN,
            Some(k) => a.states[k - 1].gamma,
            None => a.states.last().map_or(f64::NAN, |s| s.gamma),
        };
        let compression: u64 = last
            .compression
            .log
            .iter()
            .map(|r| r.iterations as u64)
            .sum();
        let shear: u64 = last.shear_log.iter().map(|r| r.iterations as u64).sum();
        RunNumbers {
            m,
            gamma0,
            ab_m,
            ab_n,
            at_over_an: s.at_over_an_saturated,
            delta: s.delta_saturated,
            axis_rotation_deg: s.max_axis_rotation_deg,
            p0,
            p_end: a.states.last().map_or(f64::NAN, |s| s.pressure),
            jammed_to_gamma,
            iterations: compression + shear,
        }
    }

    /// Column names, in the order of [`RunNumbers::values`].
    pub const COLUMNS: [&'static str; 11] = [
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
        "iterations",
    ];

    /// The numbers as floats, in the order of [`RunNumbers::COLUMNS`]
    /// (`iterations` last).
    pub fn values(&self) -> [f64; 11] {
        [
            self.m,
            self.gamma0,
            self.ab_m,
            self.ab_n,
            self.at_over_an,
            self.delta,
            self.axis_rotation_deg,
            self.p0,
            self.p_end,
            self.jammed_to_gamma,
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
