//! Tables of an analysed run: one CSV per figure of the paper and a JSON
//! summary, written atomically into `<run>/analysis/`.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::analysis::pipeline::{RunAnalysis, SelectedStates};
use crate::error::{Error, Result};
use crate::store::{field_names, records_csv, remove_temporaries_in, write_atomic};

mod rows;

pub use rows::{
    AnisotropyRow, ConditionalRow, FtRatioRow, ImpliedAnRow, ParamsVsAlphaRow, ParamsVsGammaRow,
    PfnRow, PftRow, PolarRow, TableRow,
};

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

/// One file of `<run>/analysis/`: its name and, for a CSV table, its
/// record ([`TableRow`]), whose fields are its columns in order. The one
/// schema of the tables: [`write_tables`] writes their rows and headers
/// from the records and the report names its values by their columns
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

    /// The columns of a CSV table, in order (none for `summary.json`):
    /// the field names of its record ([`TableRow`]).
    pub fn columns(self) -> &'static [&'static str] {
        self.schema().map_or(&[], |s| s.columns)
    }

    /// Whether the table has the column `name`.
    pub fn has_column(self, name: &str) -> bool {
        self.columns().contains(&name)
    }

    /// The record of a CSV table (none for `summary.json`).
    fn schema(self) -> Option<Schema> {
        Some(match self {
            Table::Anisotropies => Schema::of::<AnisotropyRow>(),
            Table::Polar => Schema::of::<PolarRow>(),
            Table::Pfn => Schema::of::<PfnRow>(),
            Table::Conditional => Schema::of::<ConditionalRow>(),
            Table::ParamsVsAlpha => Schema::of::<ParamsVsAlphaRow>(),
            Table::ParamsVsGamma => Schema::of::<ParamsVsGammaRow>(),
            Table::ImpliedAn => Schema::of::<ImpliedAnRow>(),
            Table::Pft => Schema::of::<PftRow>(),
            Table::FtRatio => Schema::of::<FtRatioRow>(),
            Table::Summary => return None,
        })
    }

    /// The content of the file `path` (this table's) for the analysis
    /// `a`: the CSV text of its rows, or the JSON of its [`Summary`].
    fn bytes(self, a: &RunAnalysis, path: &Path) -> Result<Vec<u8>> {
        if let Some(schema) = self.schema() {
            return (schema.text)(a, path);
        }
        let mut json = serde_json::to_vec_pretty(&summary(a)).map_err(|e| Error::Store {
            path: path.to_path_buf(),
            message: format!("cannot write the summary: {e}"),
        })?;
        json.push(b'\n');
        Ok(json)
    }
}

/// A CSV table's record type, erased: its columns and its text.
struct Schema {
    columns: &'static [&'static str],
    text: fn(&RunAnalysis, &Path) -> Result<Vec<u8>>,
}

impl Schema {
    fn of<R: TableRow>() -> Schema {
        Schema {
            columns: field_names::<R>(),
            text: |a, path| records_csv(path, &R::rows(a)),
        }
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
        let p = dir.join(table.file());
        write_atomic(&p, &table.bytes(a, &p)?)?;
        out.push(p);
    }
    Ok(out)
}
