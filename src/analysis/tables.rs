//! Tables of an analysed run: one CSV per figure of the paper and a JSON
//! summary, written atomically into `<run>/analysis/`.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::analysis::pipeline::{RunAnalysis, SelectedStates};
use crate::error::Result;
use crate::store::{remove_temporaries_in, write_atomic};

/// Scalar results of a run, as written to `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Number of disks.
    pub disks: usize,
    /// The shear protocol (left out of the JSON while pure shear, so that
    /// pure-shear summaries are those of before simple shear existed).
    #[serde(
        default,
        skip_serializing_if = "crate::simulation::shear::ShearProtocol::is_pure_shear"
    )]
    pub protocol: crate::simulation::shear::ShearProtocol,
    /// Number of analysed states.
    pub states: usize,
    /// Mean number of contacts per state.
    pub mean_contacts: f64,
    /// The states singled out by the figures.
    pub selected: SelectedStates,
    /// Their strains (zero, mid, saturated, largest).
    pub selected_gamma: [f64; 4],
    /// τ/p = m tanh(γ/γ₀).
    pub stress_ratio_fit: Option<forcestat::tanh_fit::TanhFit>,
    /// a_b = m tanh(nγ), joint fits (by [`Summary::ab_estimator`]).
    pub ab_fit: Option<forcestat::tanh_fit::TanhFit>,
    /// The joint fits' estimator.
    #[serde(default)]
    pub ab_estimator: forcestat::fit_joint::JointEstimator,
    /// The step scatter ratio r of the joint fits' a_b over the jammed
    /// states with γ ≥ 0.01 ([`crate::RunAnalysis::a_b_step_scatter`]):
    /// r = rms(a_b(k+1) − a_b(k))/(√2 rms σ(a_b)), at most about 1 for
    /// honest errors, far above 1 for an estimator that jumps. NaN (null)
    /// with fewer than two such states.
    #[serde(default = "nan")]
    pub a_b_step_scatter_ratio: f64,
    /// a_b = m tanh(nγ) of the free MLE, when the estimator is another.
    #[serde(default)]
    pub ab_mle_fit: Option<forcestat::tanh_fit::TanhFit>,
    /// r of the free MLE's a_b, when the estimator is another (NaN otherwise).
    #[serde(default = "nan")]
    pub a_b_step_scatter_ratio_mle: f64,
    /// a_b = m tanh(nγ), Fourier fits of the per-bin b.
    pub ab_bins_fit: Option<forcestat::tanh_fit::TanhFit>,
    /// Largest |principal-axis rotation| over jammed states with γ ≥ 0.005,
    /// degrees: the angle of the major principal stress from the strain's
    /// compression axis ([`crate::StateAnalysis::axis_rotation_deg`]).
    pub max_axis_rotation_deg: f64,
    /// Largest |τ/p − (a + a_n + a_t)/2| over states with γ > 0.
    pub max_stress_ratio_deviation: f64,
    /// Mean a_t/a_n over jammed saturated states (γ ≥ 0.01).
    pub at_over_an_saturated: f64,
    /// Joint-fit δ at saturation (mean over γ ≥ 0.01).
    pub delta_saturated: f64,
    /// Per-bin fits that failed, over all states.
    pub failed_fits: usize,
    /// γ of the first unjammed state, if any (no state from it on is fitted
    /// or averaged).
    pub unjammed_at: Option<f64>,
    /// Jammed states before the first unjammed one.
    pub jammed_states: usize,
    /// Saturated states whose joint fit put δ at its lower bound (left out
    /// of `delta_saturated`).
    pub delta_at_bound: usize,
    /// Why each fit across states that is missing failed.
    pub fit_failures: Vec<String>,
    /// How many states met which convergence criterion.
    pub criteria: CriterionCounts,
}

fn nan() -> f64 {
    f64::NAN
}

/// How many states met which convergence criterion
/// ([`dem_relax::Residuals::criterion`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct CriterionCounts {
    /// Relative residuals within the tolerance.
    pub relative: usize,
    /// Only the absolute force floor (forces at rounding level).
    pub force_floor: usize,
    /// No contacts.
    pub no_contacts: usize,
    /// Not known (contact data from elsewhere).
    pub unknown: usize,
}

impl CriterionCounts {
    /// The counts over `states`.
    pub fn of(states: &[crate::analysis::pipeline::StateAnalysis]) -> CriterionCounts {
        use dem_relax::StopReason;
        let mut c = CriterionCounts::default();
        for s in states {
            match s.criterion {
                Some(StopReason::Converged) => c.relative += 1,
                Some(StopReason::ForceFloor) => c.force_floor += 1,
                Some(StopReason::NoContacts) => c.no_contacts += 1,
                _ => c.unknown += 1,
            }
        }
        c
    }
}

fn row(s: &mut String, vals: &[f64]) {
    let parts: Vec<String> = vals.iter().map(|v| format!("{v:e}")).collect();
    s.push_str(&parts.join(","));
    s.push('\n');
}

/// One file of `<run>/analysis/`: its name and, for a CSV table, its
/// columns in order. The one schema of the tables: [`write_tables`] writes
/// their headers from it and the report names its values by it
/// ([`crate::report::ValueSource`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Table {
    /// Fig. 1: anisotropies, τ/p and its first-order check, per state: `fig1_anisotropies.csv`.
    Anisotropies,
    /// Fig. 1: mean normal force against contact direction (polar plot): `fig1_polar.csv`.
    Polar,
    /// Fig. 2: P(f_n) with the joint fit's integral and the Bessel forms: `fig2_pfn.csv`.
    Pfn,
    /// Fig. 3: the conditional P(f_n | α′) with the per-bin fits: `fig3_conditional.csv`.
    Conditional,
    /// Fig. 4: per-bin stretched-exponential parameters against α′: `fig4_params_vs_alpha.csv`.
    ParamsVsAlpha,
    /// Fig. 5: joint-fit parameters against γ: `fig5_params_vs_gamma.csv`.
    ParamsVsGamma,
    /// Fig. 6: measured and implied a_n: `fig6_an.csv`.
    ImpliedAn,
    /// Fig. 7: P(f̃_t) per state: `fig7_pft.csv`.
    Pft,
    /// Fig. 7: ⟨|f_t|⟩/⟨f_n⟩ per state: `fig7_ft_ratio.csv`.
    FtRatio,
    /// The run's [`Summary`] (JSON): `summary.json`.
    Summary,
}

impl Table {
    /// Every file, in figure order.
    pub const ALL: [Table; 10] = [
        Table::Anisotropies,
        Table::Polar,
        Table::Pfn,
        Table::Conditional,
        Table::ParamsVsAlpha,
        Table::ParamsVsGamma,
        Table::ImpliedAn,
        Table::Pft,
        Table::FtRatio,
        Table::Summary,
    ];

    /// The file name.
    pub fn file(self) -> &'static str {
        match self {
            Table::Anisotropies => "fig1_anisotropies.csv",
            Table::Polar => "fig1_polar.csv",
            Table::Pfn => "fig2_pfn.csv",
            Table::Conditional => "fig3_conditional.csv",
            Table::ParamsVsAlpha => "fig4_params_vs_alpha.csv",
            Table::ParamsVsGamma => "fig5_params_vs_gamma.csv",
            Table::ImpliedAn => "fig6_an.csv",
            Table::Pft => "fig7_pft.csv",
            Table::FtRatio => "fig7_ft_ratio.csv",
            Table::Summary => "summary.json",
        }
    }

    /// The columns of a CSV table, in order (none for `summary.json`).
    pub fn columns(self) -> &'static [&'static str] {
        match self {
            Table::Anisotropies => &[
                "step",
                "gamma",
                "a",
                "a_n",
                "a_t",
                "half_sum",
                "stress_ratio",
                "pressure",
                "shear_stress",
                "axis_rotation_deg",
                "z",
                "z_without_rattlers",
                "fourier_a",
                "fourier_a_n",
                "fourier_a_t",
                "sliding_fraction",
            ],
            Table::Polar => &["step", "gamma", "alpha_deg", "mean_f"],
            Table::Pfn => &[
                "step",
                "gamma",
                "f",
                "density",
                "sigma",
                "joint_integrated",
                "bessel_paper",
                "bessel_paper_renormalised",
                "bessel_exact",
            ],
            Table::Conditional => &[
                "step",
                "gamma",
                "bin",
                "alpha_deg",
                "f",
                "conditional",
                "sigma",
                "fit_pdf",
            ],
            Table::ParamsVsAlpha => &[
                "step",
                "gamma",
                "bin",
                "alpha_deg",
                "n",
                "mean_f",
                "nu",
                "nu_err",
                "b",
                "b_err",
                "w",
                "w_err",
                "delta",
                "delta_err",
                "ks_distance",
                "chi2_per_dof",
            ],
            Table::ParamsVsGamma => &[
                "step",
                "gamma",
                "nu",
                "nu_err",
                "b",
                "b_err",
                "w",
                "w_err",
                "delta",
                "delta_err",
                "a_b",
                "a_b_err",
                "theta_b_deg",
                "ks_distance",
                "chi2_per_dof",
                "a_b_bins",
                "a_b_bins_err",
                "theta_b_bins_deg",
                "a_b_mle",
                "a_b_mle_err",
            ],
            Table::ImpliedAn => &[
                "step",
                "gamma",
                "a_n_measured",
                "a_n_implied",
                "a_measured",
                "a_implied",
                "fourier_a_n_measured",
                "fourier_a_n_implied",
            ],
            Table::Pft => &["step", "gamma", "f", "density", "sigma"],
            Table::FtRatio => &["step", "gamma", "ft_over_fn"],
            Table::Summary => &[],
        }
    }

    /// Whether the table has the column `name`.
    pub fn has_column(self, name: &str) -> bool {
        self.columns().contains(&name)
    }

    /// The CSV header line.
    fn header(self) -> String {
        let mut h = self.columns().join(",");
        h.push('\n');
        h
    }
}

/// Computes the [`Summary`] of an analysis.
pub fn summary(a: &RunAnalysis) -> Summary {
    let sel = a.selected();
    let st = &a.states;
    let jammed = st.iter().take_while(|s| s.jammed).count();
    let sat: Vec<_> = st[..jammed]
        .iter()
        .filter(|s| s.gamma >= 0.01 - 1e-12)
        .collect();
    let mean = |v: Vec<f64>| {
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    Summary {
        disks: a.disks,
        protocol: a.protocol,
        states: st.len(),
        mean_contacts: mean(st.iter().map(|s| s.contacts as f64).collect()),
        selected: sel,
        selected_gamma: [
            st[sel.zero].gamma,
            st[sel.mid].gamma,
            st[sel.saturated].gamma,
            st[sel.largest].gamma,
        ],
        stress_ratio_fit: a.stress_ratio_fit,
        ab_fit: a.ab_fit,
        ab_estimator: a.estimator,
        a_b_step_scatter_ratio: a.a_b_step_scatter.map_or(f64::NAN, |s| s.ratio),
        ab_mle_fit: a.ab_mle_fit,
        a_b_step_scatter_ratio_mle: a.a_b_step_scatter_mle.map_or(f64::NAN, |s| s.ratio),
        ab_bins_fit: a.ab_bins_fit,
        max_axis_rotation_deg: st[..jammed]
            .iter()
            .filter(|s| s.gamma >= 0.005 - 1e-12)
            .map(|s| s.axis_rotation_deg.abs())
            .fold(0.0, f64::max),
        max_stress_ratio_deviation: st[..jammed]
            .iter()
            .filter(|s| s.gamma > 0.0)
            .map(|s| s.check.deviation.abs())
            .fold(0.0, f64::max),
        at_over_an_saturated: mean(sat.iter().map(|s| s.tensor.a_t / s.tensor.a_n).collect()),
        delta_saturated: mean(
            sat.iter()
                .filter_map(|s| s.joint.as_ref())
                .filter(|j| !j.delta_at_bound())
                .map(|j| j.params.delta)
                .collect(),
        ),
        failed_fits: st.iter().map(|s| s.failures.len()).sum(),
        unjammed_at: a.unjammed_at,
        jammed_states: jammed,
        delta_at_bound: sat
            .iter()
            .filter(|s| s.joint.as_ref().is_some_and(|j| j.delta_at_bound()))
            .count(),
        fit_failures: a.fit_failures.clone(),
        criteria: CriterionCounts::of(st),
    }
}

/// Writes every table into `dir` (usually `<run>/analysis`), after removing
/// the temporaries interrupted writes left there; returns the paths.
pub fn write_tables(a: &RunAnalysis, dir: &Path) -> Result<Vec<PathBuf>> {
    remove_temporaries_in(dir)?;
    let mut out = Vec::new();
    for table in Table::ALL {
        let text = table.text(a);
        debug_assert!(
            table.columns().is_empty()
                || text
                    .lines()
                    .all(|l| l.split(',').count() == table.columns().len()),
            "{}: rows and header differ in length",
            table.file()
        );
        let p = dir.join(table.file());
        write_atomic(&p, text.as_bytes())?;
        out.push(p);
    }
    Ok(out)
}

impl Table {
    /// The file's content for the analysis `a`: header and rows, or the
    /// JSON of its [`Summary`].
    fn text(self, a: &RunAnalysis) -> String {
        let rows: fn(&RunAnalysis, &mut String) = match self {
            Table::Anisotropies => anisotropies_rows,
            Table::Polar => polar_rows,
            Table::Pfn => pfn_rows,
            Table::Conditional => conditional_rows,
            Table::ParamsVsAlpha => params_vs_alpha_rows,
            Table::ParamsVsGamma => params_vs_gamma_rows,
            Table::ImpliedAn => implied_an_rows,
            Table::Pft => pft_rows,
            Table::FtRatio => ft_ratio_rows,
            Table::Summary => {
                let mut json =
                    serde_json::to_string_pretty(&summary(a)).expect("summary serialises");
                json.push('\n');
                return json;
            }
        };
        let mut t = self.header();
        rows(a, &mut t);
        t
    }
}

/// The rows of [`Table::Anisotropies`].
fn anisotropies_rows(a: &RunAnalysis, t: &mut String) {
    let st = &a.states;
    for s in st {
        row(
            t,
            &[
                s.step as f64,
                s.gamma,
                s.tensor.a,
                s.tensor.a_n,
                s.tensor.a_t,
                s.check.first_order,
                s.stress_ratio,
                s.pressure,
                s.shear_stress,
                s.axis_rotation_deg,
                s.z,
                s.z_without_rattlers,
                s.fourier.fabric.amplitude,
                s.fourier.normal.amplitude,
                s.fourier.tangential.amplitude,
                s.sliding_fraction,
            ],
        );
    }
}

/// The rows of [`Table::Polar`].
fn polar_rows(a: &RunAnalysis, t: &mut String) {
    let st = &a.states;
    let sel = a.selected();
    for k in [sel.zero, sel.mid, sel.saturated] {
        let s = &st[k];
        for b in &s.bin_fits {
            row(
                t,
                &[
                    s.step as f64,
                    s.gamma,
                    b.alpha_center.to_degrees(),
                    b.mean_f,
                ],
            );
        }
    }
}

/// The rows of [`Table::Pfn`].
fn pfn_rows(a: &RunAnalysis, t: &mut String) {
    let st = &a.states;
    for s in st {
        for (m, &f) in s.p_fn.centers.iter().enumerate() {
            let j = s.integrated.get(m).copied().unwrap_or(f64::NAN);
            let (bp, br, be) = s
                .bessel
                .as_ref()
                .map_or((f64::NAN, f64::NAN, f64::NAN), |b| {
                    (b.paper[m], b.paper_renormalised[m], b.exact[m])
                });
            row(
                t,
                &[
                    s.step as f64,
                    s.gamma,
                    f,
                    s.p_fn.density[m],
                    s.p_fn.sigma[m],
                    j,
                    bp,
                    br,
                    be,
                ],
            );
        }
    }
}

/// The rows of [`Table::Conditional`].
fn conditional_rows(a: &RunAnalysis, t: &mut String) {
    let st = &a.states;
    let sel = a.selected();
    let s = &st[sel.mid];
    let c = &s.conditional;
    for (k, bin) in s.bin_fits.iter().enumerate() {
        for (m, &f) in c.f_centers.iter().enumerate() {
            let fit = bin.fit.as_ref().map_or(f64::NAN, |x| x.params.pdf(f));
            row(
                t,
                &[
                    s.step as f64,
                    s.gamma,
                    k as f64,
                    bin.alpha_center.to_degrees(),
                    f,
                    c.conditional[k][m],
                    c.conditional_sigma[k][m],
                    fit,
                ],
            );
        }
    }
}

/// The rows of [`Table::ParamsVsAlpha`].
fn params_vs_alpha_rows(a: &RunAnalysis, t: &mut String) {
    let st = &a.states;
    for s in st {
        for b in &s.bin_fits {
            let (p, e, g) = match &b.fit {
                Some(f) => (
                    [f.params.nu, f.params.b, f.params.w, f.params.delta],
                    [f.errors.nu, f.errors.b, f.errors.w, f.errors.delta],
                    [f.goodness.ks_distance, f.goodness.chi2_per_dof],
                ),
                None => ([f64::NAN; 4], [f64::NAN; 4], [f64::NAN; 2]),
            };
            row(
                t,
                &[
                    s.step as f64,
                    s.gamma,
                    b.bin as f64,
                    b.alpha_center.to_degrees(),
                    b.n as f64,
                    b.mean_f,
                    p[0],
                    e[0],
                    p[1],
                    e[1],
                    p[2],
                    e[2],
                    p[3],
                    e[3],
                    g[0],
                    g[1],
                ],
            );
        }
    }
}

/// The rows of [`Table::ParamsVsGamma`].
fn params_vs_gamma_rows(a: &RunAnalysis, t: &mut String) {
    let st = &a.states;
    for s in st {
        let j = s.joint.as_ref();
        let jp = j.map_or([f64::NAN; 13], |j| {
            [
                j.params.nu,
                j.errors.nu,
                j.params.b,
                j.errors.b,
                j.params.w,
                j.errors.w,
                j.params.delta,
                j.errors.delta,
                j.params.a_b,
                j.errors.a_b,
                j.params.theta_b.to_degrees(),
                j.goodness.ks_distance,
                j.goodness.chi2_per_dof,
            ]
        });
        let bf = s.b_fourier.map_or([f64::NAN; 3], |b| {
            [
                b.harmonic.amplitude,
                b.amplitude_err,
                b.harmonic.phase.to_degrees(),
            ]
        });
        // The free MLE: beside another estimator's fit, or the fit itself.
        let mle = s
            .joint_mle
            .as_ref()
            .or(j.filter(|j| j.estimator == forcestat::fit_joint::JointEstimator::Mle));
        let mle = mle.map_or([f64::NAN; 2], |m| [m.params.a_b, m.errors.a_b]);
        let mut v = vec![s.step as f64, s.gamma];
        v.extend_from_slice(&jp);
        v.extend_from_slice(&bf);
        v.extend_from_slice(&mle);
        row(t, &v);
    }
}

/// The rows of [`Table::ImpliedAn`].
fn implied_an_rows(a: &RunAnalysis, t: &mut String) {
    let st = &a.states;
    for s in st {
        let imp = s.joint.as_ref().map(|j| j.implied);
        row(
            t,
            &[
                s.step as f64,
                s.gamma,
                s.tensor.a_n,
                imp.map_or(f64::NAN, |i| i.tensor_a_n),
                s.tensor.a,
                imp.map_or(f64::NAN, |i| i.tensor_a),
                s.fourier.normal.amplitude,
                imp.map_or(f64::NAN, |i| i.normal.amplitude),
            ],
        );
    }
}

/// The rows of [`Table::Pft`].
fn pft_rows(a: &RunAnalysis, t: &mut String) {
    let st = &a.states;
    for s in st {
        for (m, &f) in s.p_ft.centers.iter().enumerate() {
            row(
                t,
                &[
                    s.step as f64,
                    s.gamma,
                    f,
                    s.p_ft.density[m],
                    s.p_ft.sigma[m],
                ],
            );
        }
    }
}

/// The rows of [`Table::FtRatio`].
fn ft_ratio_rows(a: &RunAnalysis, t: &mut String) {
    let st = &a.states;
    for s in st {
        row(t, &[s.step as f64, s.gamma, s.ft_over_fn]);
    }
}
