//! The rows of the CSV tables of `<run>/analysis/`, one record type per
//! table: its fields are the table's columns, in order (the header is
//! their names, [`crate::store::field_names`]). Every number is written as
//! `{:e}` (`1.5e-3`, `1.2e1` for a count, `NaN` for a value that does not
//! exist, e.g. a fit that failed) and reads back to the same bits; the
//! records deserialise from the files with the csv crate.
//!
//! Units: lengths in the mean radius r̄, forces in k_n r̄, stresses in k_n
//! (docs/physics.md); normalised forces f in their state's mean
//! (f_n = F_n/⟨F_n⟩, f̃_t = |f_t|/⟨|f_t|⟩); angles in degrees. Contact
//! orientations α′ are measured from the compression direction
//! ([`crate::analysis::pipeline`]); the joint model is
//! P(f, α′) ∝ f^ν exp(−|(f − b(α′))/(2w)|^δ), b(α′) = b[1 + a_b cos 2(α′ − θ_b)]
//! (paper Eq. 6; per angular bin, the stretched exponential of Eq. 3 with
//! its own ν, b, w, δ).

use forcestat::fit_joint::JointEstimator;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::analysis::pipeline::RunAnalysis;
use crate::store::exp;

/// The record of one CSV table: its rows from an analysis.
pub trait TableRow: Serialize + DeserializeOwned {
    /// The table's rows for the analysis `a`, in file order.
    fn rows(a: &RunAnalysis) -> Vec<Self>;
}

/// A row of `fig1_anisotropies.csv` (Fig. 1): one per state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AnisotropyRow {
    /// State number.
    #[serde(with = "exp")]
    pub step: usize,
    /// Strain γ.
    #[serde(with = "exp")]
    pub gamma: f64,
    /// Signed fabric anisotropy a = 2(F₁₁ − F₂₂) in the principal stress
    /// frame (tensor method).
    #[serde(with = "exp")]
    pub a: f64,
    /// Signed normal-force anisotropy a_n (tensor method).
    #[serde(with = "exp")]
    pub a_n: f64,
    /// Signed tangential-force anisotropy a_t (tensor method).
    #[serde(with = "exp")]
    pub a_t: f64,
    /// The first-order stress–force–fabric relation (a + a_n + a_t)/2,
    /// to compare with τ/p.
    #[serde(with = "exp")]
    pub half_sum: f64,
    /// τ/p.
    #[serde(with = "exp")]
    pub stress_ratio: f64,
    /// Pressure p = (σ₁ + σ₂)/2 of σ = (1/A) Σ_c F ⊗ l, in k_n.
    #[serde(with = "exp")]
    pub pressure: f64,
    /// Shear stress τ = (σ₂ − σ₁)/2, in k_n.
    #[serde(with = "exp")]
    pub shear_stress: f64,
    /// Angle of the major principal stress from the strain's compression
    /// axis, degrees in (−90, 90].
    #[serde(with = "exp")]
    pub axis_rotation_deg: f64,
    /// Coordination number Z = 2 N_c/N.
    #[serde(with = "exp")]
    pub z: f64,
    /// Coordination number without rattlers.
    #[serde(with = "exp")]
    pub z_without_rattlers: f64,
    /// Fourier fabric amplitude a of P(α) ∝ 1 + a cos 2(α − θ_c) (free
    /// phase, raw α; ≥ 0).
    #[serde(with = "exp")]
    pub fourier_a: f64,
    /// Fourier amplitude a_n of f̄_n(α) = A₀[1 + a_n cos 2(α − θ_n)].
    #[serde(with = "exp")]
    pub fourier_a_n: f64,
    /// Fourier amplitude a_t of f̄_t(α).
    #[serde(with = "exp")]
    pub fourier_a_t: f64,
    /// Fraction of sliding contacts (|f_t| = μ f_n).
    #[serde(with = "exp")]
    pub sliding_fraction: f64,
}

impl TableRow for AnisotropyRow {
    fn rows(a: &RunAnalysis) -> Vec<AnisotropyRow> {
        a.states
            .iter()
            .map(|s| AnisotropyRow {
                step: s.step,
                gamma: s.gamma,
                a: s.tensor.a,
                a_n: s.tensor.a_n,
                a_t: s.tensor.a_t,
                half_sum: s.check.first_order,
                stress_ratio: s.stress_ratio,
                pressure: s.pressure,
                shear_stress: s.shear_stress,
                axis_rotation_deg: s.axis_rotation_deg,
                z: s.z,
                z_without_rattlers: s.z_without_rattlers,
                fourier_a: s.fourier.fabric.amplitude,
                fourier_a_n: s.fourier.normal.amplitude,
                fourier_a_t: s.fourier.tangential.amplitude,
                sliding_fraction: s.sliding_fraction,
            })
            .collect()
    }
}

/// A row of `fig1_polar.csv` (Fig. 1, polar insets): one per angular bin
/// of the states γ = 0, mid-rise and saturated
/// ([`RunAnalysis::selected`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PolarRow {
    /// State number.
    #[serde(with = "exp")]
    pub step: usize,
    /// Strain γ.
    #[serde(with = "exp")]
    pub gamma: f64,
    /// Centre of the angular bin, α′ in degrees.
    #[serde(with = "exp")]
    pub alpha_deg: f64,
    /// Mean normal force in the bin, f̄_n(α′) = ⟨F_n⟩_bin/⟨F_n⟩.
    #[serde(with = "exp")]
    pub mean_f: f64,
}

impl TableRow for PolarRow {
    fn rows(a: &RunAnalysis) -> Vec<PolarRow> {
        let sel = a.selected();
        [sel.zero, sel.mid, sel.saturated]
            .into_iter()
            .flat_map(|k| {
                let s = &a.states[k];
                s.bin_fits.iter().map(move |b| PolarRow {
                    step: s.step,
                    gamma: s.gamma,
                    alpha_deg: b.alpha_center.to_degrees(),
                    mean_f: b.mean_f,
                })
            })
            .collect()
    }
}

/// A row of `fig2_pfn.csv` (Fig. 2): one per force bin of every state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PfnRow {
    /// State number.
    #[serde(with = "exp")]
    pub step: usize,
    /// Strain γ.
    #[serde(with = "exp")]
    pub gamma: f64,
    /// Centre of the force bin, f_n = F_n/⟨F_n⟩.
    #[serde(with = "exp")]
    pub f: f64,
    /// Histogram density P(f_n) = n_k/(N Δf).
    #[serde(with = "exp")]
    pub density: f64,
    /// Its multinomial standard deviation.
    #[serde(with = "exp")]
    pub sigma: f64,
    /// The joint fit's marginal P(f) = ∫ P(f, α′) dα′ (paper Eq. 7,
    /// integrated numerically).
    #[serde(with = "exp")]
    pub joint_integrated: f64,
    /// The Bessel form (δ = 2) of the joint fit's parameters, as the paper
    /// writes it (Eq. 7 with its 2π/N).
    #[serde(with = "exp")]
    pub bessel_paper: f64,
    /// The same renormalised to integrate to 1.
    #[serde(with = "exp")]
    pub bessel_paper_renormalised: f64,
    /// The exact δ = 2 marginal (series).
    #[serde(with = "exp")]
    pub bessel_exact: f64,
}

impl TableRow for PfnRow {
    fn rows(a: &RunAnalysis) -> Vec<PfnRow> {
        a.states
            .iter()
            .flat_map(|s| {
                s.p_fn.centers.iter().enumerate().map(move |(m, &f)| {
                    let (bessel_paper, bessel_paper_renormalised, bessel_exact) = s
                        .bessel
                        .as_ref()
                        .map_or((f64::NAN, f64::NAN, f64::NAN), |b| {
                            (b.paper[m], b.paper_renormalised[m], b.exact[m])
                        });
                    PfnRow {
                        step: s.step,
                        gamma: s.gamma,
                        f,
                        density: s.p_fn.density[m],
                        sigma: s.p_fn.sigma[m],
                        joint_integrated: s.integrated.get(m).copied().unwrap_or(f64::NAN),
                        bessel_paper,
                        bessel_paper_renormalised,
                        bessel_exact,
                    }
                })
            })
            .collect()
    }
}

/// A row of `fig3_conditional.csv` (Fig. 3): one per angular and force
/// bin of the mid-rise state ([`RunAnalysis::selected`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConditionalRow {
    /// State number.
    #[serde(with = "exp")]
    pub step: usize,
    /// Strain γ.
    #[serde(with = "exp")]
    pub gamma: f64,
    /// Angular bin k (0 centred on the compression direction).
    #[serde(with = "exp")]
    pub bin: usize,
    /// Its centre, α′ in degrees.
    #[serde(with = "exp")]
    pub alpha_deg: f64,
    /// Centre of the force bin, f_n = F_n/⟨F_n⟩.
    #[serde(with = "exp")]
    pub f: f64,
    /// Histogram density P(f_n | α′_k) = n_km/(N_k Δf).
    #[serde(with = "exp")]
    pub conditional: f64,
    /// Its multinomial standard deviation.
    #[serde(with = "exp")]
    pub sigma: f64,
    /// The bin's stretched-exponential fit (paper Eq. 3) at f.
    #[serde(with = "exp")]
    pub fit_pdf: f64,
}

impl TableRow for ConditionalRow {
    fn rows(a: &RunAnalysis) -> Vec<ConditionalRow> {
        let s = &a.states[a.selected().mid];
        let c = &s.conditional;
        s.bin_fits
            .iter()
            .enumerate()
            .flat_map(|(k, bin)| {
                c.f_centers
                    .iter()
                    .enumerate()
                    .map(move |(m, &f)| ConditionalRow {
                        step: s.step,
                        gamma: s.gamma,
                        bin: k,
                        alpha_deg: bin.alpha_center.to_degrees(),
                        f,
                        conditional: c.conditional[k][m],
                        sigma: c.conditional_sigma[k][m],
                        fit_pdf: bin.fit.as_ref().map_or(f64::NAN, |x| x.params.pdf(f)),
                    })
            })
            .collect()
    }
}

/// A row of `fig4_params_vs_alpha.csv` (Fig. 4): the stretched-exponential
/// fit (paper Eq. 3) of one angular bin of every state, with standard
/// errors; NaN where the bin's fit failed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ParamsVsAlphaRow {
    /// State number.
    #[serde(with = "exp")]
    pub step: usize,
    /// Strain γ.
    #[serde(with = "exp")]
    pub gamma: f64,
    /// Angular bin k.
    #[serde(with = "exp")]
    pub bin: usize,
    /// Its centre, α′ in degrees.
    #[serde(with = "exp")]
    pub alpha_deg: f64,
    /// Contacts in the bin.
    #[serde(with = "exp")]
    pub n: usize,
    /// Their mean normal force f̄_n(α′).
    #[serde(with = "exp")]
    pub mean_f: f64,
    /// Power-law exponent ν.
    #[serde(with = "exp")]
    pub nu: f64,
    /// σ(ν).
    #[serde(with = "exp")]
    pub nu_err: f64,
    /// Shift b.
    #[serde(with = "exp")]
    pub b: f64,
    /// σ(b).
    #[serde(with = "exp")]
    pub b_err: f64,
    /// Width w.
    #[serde(with = "exp")]
    pub w: f64,
    /// σ(w).
    #[serde(with = "exp")]
    pub w_err: f64,
    /// Stretching exponent δ.
    #[serde(with = "exp")]
    pub delta: f64,
    /// σ(δ).
    #[serde(with = "exp")]
    pub delta_err: f64,
    /// Kolmogorov–Smirnov distance of the fit from the bin's forces.
    #[serde(with = "exp")]
    pub ks_distance: f64,
    /// Pearson χ² per degree of freedom.
    #[serde(with = "exp")]
    pub chi2_per_dof: f64,
}

impl TableRow for ParamsVsAlphaRow {
    fn rows(a: &RunAnalysis) -> Vec<ParamsVsAlphaRow> {
        a.states
            .iter()
            .flat_map(|s| {
                s.bin_fits.iter().map(move |b| {
                    let (p, e, g) = match &b.fit {
                        Some(f) => (
                            [f.params.nu, f.params.b, f.params.w, f.params.delta],
                            [f.errors.nu, f.errors.b, f.errors.w, f.errors.delta],
                            [f.goodness.ks_distance, f.goodness.chi2_per_dof],
                        ),
                        None => ([f64::NAN; 4], [f64::NAN; 4], [f64::NAN; 2]),
                    };
                    ParamsVsAlphaRow {
                        step: s.step,
                        gamma: s.gamma,
                        bin: b.bin,
                        alpha_deg: b.alpha_center.to_degrees(),
                        n: b.n,
                        mean_f: b.mean_f,
                        nu: p[0],
                        nu_err: e[0],
                        b: p[1],
                        b_err: e[1],
                        w: p[2],
                        w_err: e[2],
                        delta: p[3],
                        delta_err: e[3],
                        ks_distance: g[0],
                        chi2_per_dof: g[1],
                    }
                })
            })
            .collect()
    }
}

/// A row of `fig5_params_vs_gamma.csv` (Fig. 5): one per state, the joint
/// fit's parameters (by the run's estimator) with standard errors, the
/// Fourier fit of the per-bin b and the free MLE's a_b; NaN where a fit
/// is missing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ParamsVsGammaRow {
    /// State number.
    #[serde(with = "exp")]
    pub step: usize,
    /// Strain γ.
    #[serde(with = "exp")]
    pub gamma: f64,
    /// Joint fit: power-law exponent ν.
    #[serde(with = "exp")]
    pub nu: f64,
    /// σ(ν).
    #[serde(with = "exp")]
    pub nu_err: f64,
    /// Joint fit: shift b.
    #[serde(with = "exp")]
    pub b: f64,
    /// σ(b).
    #[serde(with = "exp")]
    pub b_err: f64,
    /// Joint fit: width w.
    #[serde(with = "exp")]
    pub w: f64,
    /// σ(w).
    #[serde(with = "exp")]
    pub w_err: f64,
    /// Joint fit: stretching exponent δ.
    #[serde(with = "exp")]
    pub delta: f64,
    /// σ(δ).
    #[serde(with = "exp")]
    pub delta_err: f64,
    /// Joint fit: relative amplitude a_b of b(α′) (≥ 0).
    #[serde(with = "exp")]
    pub a_b: f64,
    /// σ(a_b).
    #[serde(with = "exp")]
    pub a_b_err: f64,
    /// Joint fit: direction θ_b of the largest b(α′), degrees.
    #[serde(with = "exp")]
    pub theta_b_deg: f64,
    /// Kolmogorov–Smirnov distance of the joint fit.
    #[serde(with = "exp")]
    pub ks_distance: f64,
    /// Pearson χ² per degree of freedom of the joint fit.
    #[serde(with = "exp")]
    pub chi2_per_dof: f64,
    /// Amplitude a_b of the Fourier fit b(α′) = b₀[1 + a_b cos 2(α′ − θ_b)]
    /// of the per-bin b.
    #[serde(with = "exp")]
    pub a_b_bins: f64,
    /// Its σ(a_b).
    #[serde(with = "exp")]
    pub a_b_bins_err: f64,
    /// Its θ_b, degrees.
    #[serde(with = "exp")]
    pub theta_b_bins_deg: f64,
    /// a_b of the free MLE (the joint fit itself when the estimator is the
    /// MLE).
    #[serde(with = "exp")]
    pub a_b_mle: f64,
    /// Its σ(a_b).
    #[serde(with = "exp")]
    pub a_b_mle_err: f64,
}

impl TableRow for ParamsVsGammaRow {
    fn rows(a: &RunAnalysis) -> Vec<ParamsVsGammaRow> {
        a.states
            .iter()
            .map(|s| {
                let j = s.joint.as_ref();
                let field = |f: fn(&forcestat::fit_joint::JointFit) -> f64| j.map_or(f64::NAN, f);
                let bins = |f: fn(&forcestat::fourier_fit::HarmonicFit) -> f64| {
                    s.b_fourier.as_ref().map_or(f64::NAN, f)
                };
                // The free MLE: beside another estimator's fit, or the fit itself.
                let mle = s
                    .joint_mle
                    .as_ref()
                    .or(j.filter(|j| j.estimator == JointEstimator::Mle));
                ParamsVsGammaRow {
                    step: s.step,
                    gamma: s.gamma,
                    nu: field(|j| j.params.nu),
                    nu_err: field(|j| j.errors.nu),
                    b: field(|j| j.params.b),
                    b_err: field(|j| j.errors.b),
                    w: field(|j| j.params.w),
                    w_err: field(|j| j.errors.w),
                    delta: field(|j| j.params.delta),
                    delta_err: field(|j| j.errors.delta),
                    a_b: field(|j| j.params.a_b),
                    a_b_err: field(|j| j.errors.a_b),
                    theta_b_deg: field(|j| j.params.theta_b.to_degrees()),
                    ks_distance: field(|j| j.goodness.ks_distance),
                    chi2_per_dof: field(|j| j.goodness.chi2_per_dof),
                    a_b_bins: bins(|b| b.harmonic.amplitude),
                    a_b_bins_err: bins(|b| b.amplitude_err),
                    theta_b_bins_deg: bins(|b| b.harmonic.phase.to_degrees()),
                    a_b_mle: mle.map_or(f64::NAN, |m| m.params.a_b),
                    a_b_mle_err: mle.map_or(f64::NAN, |m| m.errors.a_b),
                }
            })
            .collect()
    }
}

/// A row of `fig6_an.csv` (Fig. 6): one per state, the anisotropies
/// measured and those the joint fit implies (NaN without a joint fit).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImpliedAnRow {
    /// State number.
    #[serde(with = "exp")]
    pub step: usize,
    /// Strain γ.
    #[serde(with = "exp")]
    pub gamma: f64,
    /// Signed a_n of the contacts (tensor method).
    #[serde(with = "exp")]
    pub a_n_measured: f64,
    /// Signed a_n the joint fit implies, in the frame of θ_b.
    #[serde(with = "exp")]
    pub a_n_implied: f64,
    /// Signed fabric anisotropy a of the contacts (tensor method).
    #[serde(with = "exp")]
    pub a_measured: f64,
    /// Signed a the joint fit implies, 2(F₁₁ − F₂₂) in the frame of θ_b.
    #[serde(with = "exp")]
    pub a_implied: f64,
    /// Fourier amplitude a_n of the contacts' f̄_n(α).
    #[serde(with = "exp")]
    pub fourier_a_n_measured: f64,
    /// Fourier amplitude a_n of the joint fit's f̄_n(α).
    #[serde(with = "exp")]
    pub fourier_a_n_implied: f64,
}

impl TableRow for ImpliedAnRow {
    fn rows(a: &RunAnalysis) -> Vec<ImpliedAnRow> {
        a.states
            .iter()
            .map(|s| {
                let imp = s.joint.as_ref().map(|j| j.implied);
                ImpliedAnRow {
                    step: s.step,
                    gamma: s.gamma,
                    a_n_measured: s.tensor.a_n,
                    a_n_implied: imp.map_or(f64::NAN, |i| i.tensor_a_n),
                    a_measured: s.tensor.a,
                    a_implied: imp.map_or(f64::NAN, |i| i.tensor_a),
                    fourier_a_n_measured: s.fourier.normal.amplitude,
                    fourier_a_n_implied: imp.map_or(f64::NAN, |i| i.normal.amplitude),
                }
            })
            .collect()
    }
}

/// A row of `fig7_pft.csv` (Fig. 7): one per force bin of every state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PftRow {
    /// State number.
    #[serde(with = "exp")]
    pub step: usize,
    /// Strain γ.
    #[serde(with = "exp")]
    pub gamma: f64,
    /// Centre of the force bin, f̃_t = |f_t|/⟨|f_t|⟩.
    #[serde(with = "exp")]
    pub f: f64,
    /// Histogram density P(f̃_t).
    #[serde(with = "exp")]
    pub density: f64,
    /// Its multinomial standard deviation.
    #[serde(with = "exp")]
    pub sigma: f64,
}

impl TableRow for PftRow {
    fn rows(a: &RunAnalysis) -> Vec<PftRow> {
        a.states
            .iter()
            .flat_map(|s| {
                s.p_ft
                    .centers
                    .iter()
                    .enumerate()
                    .map(move |(m, &f)| PftRow {
                        step: s.step,
                        gamma: s.gamma,
                        f,
                        density: s.p_ft.density[m],
                        sigma: s.p_ft.sigma[m],
                    })
            })
            .collect()
    }
}

/// A row of `fig7_ft_ratio.csv` (Fig. 7): one per state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FtRatioRow {
    /// State number.
    #[serde(with = "exp")]
    pub step: usize,
    /// Strain γ.
    #[serde(with = "exp")]
    pub gamma: f64,
    /// ⟨|f_t|⟩/⟨f_n⟩.
    #[serde(with = "exp")]
    pub ft_over_fn: f64,
}

impl TableRow for FtRatioRow {
    fn rows(a: &RunAnalysis) -> Vec<FtRatioRow> {
        a.states
            .iter()
            .map(|s| FtRatioRow {
                step: s.step,
                gamma: s.gamma,
                ft_over_fn: s.ft_over_fn,
            })
            .collect()
    }
}
