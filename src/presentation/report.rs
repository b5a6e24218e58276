//! The report of an analysed run: tables, figures and `report.md`.
//!
//! [`write_report`] writes, for a run directory `<run>`:
//!
//! | path | content |
//! |---|---|
//! | `<run>/analysis/*.csv`, `summary.json` | the tables ([`crate::tables::write_tables`]) |
//! | `<run>/figures/<name>.svg`, `.png` | one figure per figure of the paper (`fig1_stress` … `fig7_ft`) and `force_network`, drawn with plotters; PNG text in the embedded DejaVu Sans ([`FigureFiles`]) |
//! | `<run>/report.md` | figures, measured values beside the paper's, fit quality, conventions |
//!
//! Every number of the report comes from the [`RunAnalysis`] the tables are
//! written from. The table of measured values names, for each number, where
//! it is in the tables (a `summary.json` path such as
//! `stress_ratio_fit.m`, or `file.csv:column:reduction`), so the report can
//! be checked against them ([`ValueSource`]).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::analysis::pipeline::RunAnalysis;
use crate::analysis::tables::{self, Summary, Table};
use crate::error::Result;
use crate::presentation::figures;
use crate::presentation::figures::Figure;
pub use crate::presentation::figures::FigureFiles;
use crate::simulation::shear::ShearProtocol;
use crate::store::write_atomic;

/// What [`write_report`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportFiles {
    /// The tables, in `<run>/analysis/`.
    pub tables: Vec<PathBuf>,
    /// The figures, in `<run>/figures/`.
    pub figures: Vec<FigureFiles>,
    /// `<run>/report.md`.
    pub report: PathBuf,
}

/// Writes tables, figures and `report.md` of the analysed run in `run_dir`.
pub fn write_report(run_dir: &Path, a: &RunAnalysis) -> Result<ReportFiles> {
    let tables = tables::write_tables(a, &run_dir.join("analysis"))?;
    let figs: Vec<Figure> = figures::build_all(run_dir, a)?;
    let files = figures::write_figures(&figs, &run_dir.join("figures"))?;
    let md = report_markdown(a, &files, run_dir);
    let report = run_dir.join("report.md");
    write_atomic(&report, md.as_bytes())?;
    Ok(ReportFiles {
        tables,
        figures: files,
        report,
    })
}

/// How a column of a table is reduced to one reported number (over its
/// finite values).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reduction {
    /// The smallest value.
    Min,
    /// The largest value.
    Max,
    /// The lower median.
    Median,
    /// For [`Table::Pft`]'s `density`: the largest L1 distance
    /// `Σ|P_γ(f̃_t) − P_0(f̃_t)| Δf` of any state from the first.
    MaxL1FromFirst,
}

impl Reduction {
    /// Every reduction.
    pub const ALL: [Reduction; 4] = [
        Reduction::Min,
        Reduction::Max,
        Reduction::Median,
        Reduction::MaxL1FromFirst,
    ];

    /// Its name in a report key.
    pub fn name(self) -> &'static str {
        match self {
            Reduction::Min => "min",
            Reduction::Max => "max",
            Reduction::Median => "median",
            Reduction::MaxL1FromFirst => "max_l1_from_first",
        }
    }
}

/// Where a reported number is found in the tables.
#[derive(Debug, Clone, PartialEq)]
pub enum ValueSource {
    /// A field of `summary.json`, as a dotted path (`stress_ratio_fit.m`).
    Summary(String),
    /// A reduction of one column of a CSV table.
    Table {
        /// The table.
        table: Table,
        /// One of its [`Table::columns`].
        column: &'static str,
        /// How the column is reduced.
        reduction: Reduction,
    },
}

impl ValueSource {
    /// Parses a key printed in the report: a `summary.json` path, or
    /// `file.csv:column:reduction` naming a table, one of its columns and
    /// a [`Reduction`]. `None` for anything else.
    pub fn parse(key: &str) -> Option<ValueSource> {
        let parts: Vec<&str> = key.split(':').collect();
        match parts.as_slice() {
            [path] => Some(ValueSource::Summary((*path).to_string())),
            [file, column, reduction] => {
                let table = Table::ALL.into_iter().find(|t| t.file() == *file)?;
                let column = table.columns().iter().find(|c| *c == column)?;
                let reduction = Reduction::ALL
                    .into_iter()
                    .find(|r| r.name() == *reduction)?;
                Some(ValueSource::Table {
                    table,
                    column,
                    reduction,
                })
            }
            _ => None,
        }
    }

    /// The key as printed in the report.
    pub fn key(&self) -> String {
        match self {
            ValueSource::Summary(p) => p.clone(),
            ValueSource::Table {
                table,
                column,
                reduction,
            } => format!("{}:{column}:{}", table.file(), reduction.name()),
        }
    }
}

/// One measured number of the report.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportValue {
    /// What it is.
    pub quantity: String,
    /// Where it is in the tables.
    pub source: ValueSource,
    /// The value.
    pub value: f64,
    /// The paper's value or statement.
    pub paper: String,
}

/// Formats with 4 significant digits (plain decimals where readable).
pub(crate) fn format_value(v: f64) -> String {
    if !v.is_finite() {
        return "NaN".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if v.fract() == 0.0 && a < 1e15 {
        return format!("{v:.0}");
    }
    if (1e-3..1e5).contains(&a) {
        let digits = (3 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.3e}")
    }
}

/// Lower median of the finite values (NaN if none).
pub(crate) fn median(values: impl IntoIterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[(v.len() - 1) / 2]
}

fn fin_min(v: impl IntoIterator<Item = f64>) -> f64 {
    v.into_iter()
        .filter(|x| x.is_finite())
        .fold(f64::NAN, f64::min)
}

fn fin_max(v: impl IntoIterator<Item = f64>) -> f64 {
    v.into_iter()
        .filter(|x| x.is_finite())
        .fold(f64::NAN, f64::max)
}

/// The largest L1 distance of any state's P(f̃_t) from the first state's.
pub(crate) fn pft_max_l1_from_first(a: &RunAnalysis) -> f64 {
    let Some(first) = a.states.first() else {
        return f64::NAN;
    };
    let h0 = &first.p_ft;
    a.states
        .iter()
        .map(|s| {
            s.p_ft
                .density
                .iter()
                .zip(&h0.density)
                .zip(h0.edges.windows(2))
                .map(|((d, d0), e)| (d - d0).abs() * (e[1] - e[0]))
                .sum::<f64>()
        })
        .fold(0.0, f64::max)
}

fn summary_value(quantity: &str, path: &str, value: f64, paper: &str) -> ReportValue {
    ReportValue {
        quantity: quantity.into(),
        source: ValueSource::Summary(path.into()),
        value,
        paper: paper.into(),
    }
}

/// A value reduced from a table's column. A column the table does not
/// have is a bug of the report, caught by the tests (`debug_assert`).
fn table_value(
    quantity: &str,
    (table, column, reduction): (Table, &'static str, Reduction),
    value: f64,
    paper: &str,
) -> ReportValue {
    debug_assert!(
        table.has_column(column),
        "{} has no column {column}",
        table.file()
    );
    ReportValue {
        quantity: quantity.into(),
        source: ValueSource::Table {
            table,
            column,
            reduction,
        },
        value,
        paper: paper.into(),
    }
}

/// The measured values of the report, computed from the analysis (the
/// `summary.json` ones through [`tables::summary`]).
/// The measured values of the report, computed from the analysis (the
/// `summary.json` ones through [`tables::summary`]).
pub fn report_values(a: &RunAnalysis) -> Vec<ReportValue> {
    let sm: Summary = tables::summary(a);
    [
        size_values(&sm),
        stress_ratio_values(&sm),
        ab_values(&sm),
        saturation_values(&sm),
        tangential_values(a),
        goodness_values(a, &sm),
    ]
    .concat()
}

/// The size of the run.
fn size_values(sm: &Summary) -> Vec<ReportValue> {
    vec![
        summary_value("disks", "disks", sm.disks as f64, "≈ 20 000"),
        summary_value("analysed states", "states", sm.states as f64, "—"),
        summary_value(
            "mean contacts per state",
            "mean_contacts",
            sm.mean_contacts,
            "—",
        ),
    ]
}

/// The τ/p fit across states.
fn stress_ratio_values(sm: &Summary) -> Vec<ReportValue> {
    let nan = f64::NAN;
    let sr = sm.stress_ratio_fit.as_ref();
    vec![
        summary_value(
            "τ/p = m tanh(γ/γ₀): m",
            "stress_ratio_fit.m",
            sr.map_or(nan, |f| f.m),
            "0.167",
        ),
        summary_value(
            "  σ(m)",
            "stress_ratio_fit.m_err",
            sr.map_or(nan, |f| f.m_err),
            "—",
        ),
        summary_value(
            "  γ₀",
            "stress_ratio_fit.gamma0",
            sr.map_or(nan, |f| f.gamma0),
            "0.005",
        ),
        summary_value(
            "  σ(γ₀)",
            "stress_ratio_fit.gamma0_err",
            sr.map_or(nan, |f| f.gamma0_err),
            "—",
        ),
        summary_value(
            "  rms residual",
            "stress_ratio_fit.residual_rms",
            sr.map_or(nan, |f| f.residual_rms),
            "—",
        ),
    ]
}

/// The a_b fit across states (joint fits).
fn ab_values(sm: &Summary) -> Vec<ReportValue> {
    let nan = f64::NAN;
    let ab = sm.ab_fit.as_ref();
    let mut values = vec![
        summary_value(
            &format!("a_b = m tanh(nγ), joint fits ({}): m", sm.ab_estimator),
            "ab_fit.m",
            ab.map_or(nan, |f| f.m),
            "0.51",
        ),
        summary_value("  σ(m)", "ab_fit.m_err", ab.map_or(nan, |f| f.m_err), "—"),
        summary_value("  n", "ab_fit.rate", ab.map_or(nan, |f| f.rate), "124.5"),
        summary_value(
            "  σ(n)",
            "ab_fit.rate_err",
            ab.map_or(nan, |f| f.rate_err),
            "—",
        ),
        summary_value(
            "  rms residual",
            "ab_fit.residual_rms",
            ab.map_or(nan, |f| f.residual_rms),
            "—",
        ),
        summary_value(
            "  a_b step scatter ratio r (γ ≥ 0.01; ≲ 1 for honest errors)",
            "a_b_step_scatter_ratio",
            sm.a_b_step_scatter_ratio,
            "—",
        ),
    ];
    if let Some(f) = &sm.ab_mle_fit {
        values.extend([
            summary_value("a_b = m tanh(nγ), free MLE: m", "ab_mle_fit.m", f.m, "0.51"),
            summary_value("  n", "ab_mle_fit.rate", f.rate, "124.5"),
            summary_value(
                "  a_b step scatter ratio r of the free MLE",
                "a_b_step_scatter_ratio_mle",
                sm.a_b_step_scatter_ratio_mle,
                "—",
            ),
        ]);
    }
    values
}

/// The a_b fit of the per-bin b, and the values at saturation.
fn saturation_values(sm: &Summary) -> Vec<ReportValue> {
    let nan = f64::NAN;
    let abb = sm.ab_bins_fit.as_ref();
    vec![
        summary_value(
            "a_b = m tanh(nγ), per-bin b: m",
            "ab_bins_fit.m",
            abb.map_or(nan, |f| f.m),
            "0.51",
        ),
        summary_value(
            "  n",
            "ab_bins_fit.rate",
            abb.map_or(nan, |f| f.rate),
            "124.5",
        ),
        summary_value(
            "  rms residual",
            "ab_bins_fit.residual_rms",
            abb.map_or(nan, |f| f.residual_rms),
            "—",
        ),
        summary_value(
            "δ of the joint fit at saturation (γ ≥ 0.01, mean)",
            "delta_saturated",
            sm.delta_saturated,
            "below but near 2",
        ),
        summary_value(
            "a_t/a_n at saturation (γ ≥ 0.01, mean)",
            "at_over_an_saturated",
            sm.at_over_an_saturated,
            "≈ 0.1 (an order of magnitude below)",
        ),
        if sm.protocol.rotating_frame() {
            summary_value(
                "largest angle of the major principal stress from the strain's compression axis (−45°) for γ ≥ 0.005 [deg]",
                "max_axis_rotation_deg",
                sm.max_axis_rotation_deg,
                "— (pure shear: < 1.13)",
            )
        } else {
            summary_value(
                "largest principal-axis rotation for γ ≥ 0.005 [deg]",
                "max_axis_rotation_deg",
                sm.max_axis_rotation_deg,
                "< 1.13",
            )
        },
        summary_value(
            "largest |τ/p − (a + a_n + a_t)/2|",
            "max_stress_ratio_deviation",
            sm.max_stress_ratio_deviation,
            "very small",
        ),
    ]
}

/// The tangential forces over the states.
fn tangential_values(a: &RunAnalysis) -> Vec<ReportValue> {
    let st = &a.states;
    vec![
        table_value(
            "⟨|f_t|⟩/⟨f_n⟩, smallest over states",
            (Table::FtRatio, "ft_over_fn", Reduction::Min),
            fin_min(st.iter().map(|s| s.ft_over_fn)),
            "—",
        ),
        table_value(
            "⟨|f_t|⟩/⟨f_n⟩, largest over states",
            (Table::FtRatio, "ft_over_fn", Reduction::Max),
            fin_max(st.iter().map(|s| s.ft_over_fn)),
            "—",
        ),
        table_value(
            "largest ∫|P_γ(f̃_t) − P_0(f̃_t)| df over states",
            (Table::Pft, "density", Reduction::MaxL1FromFirst),
            pft_max_l1_from_first(a),
            "nearly invariant",
        ),
    ]
}

/// The goodness of the per-state fits.
fn goodness_values(a: &RunAnalysis, sm: &Summary) -> Vec<ReportValue> {
    let st = &a.states;
    // Goodness of the per-state fits.
    let joint = |f: &dyn Fn(&forcestat::fit_joint::JointFit) -> f64| -> Vec<f64> {
        st.iter()
            .map(|s| s.joint.as_ref().map_or(f64::NAN, f))
            .collect()
    };
    let bins = |f: &dyn Fn(&forcestat::fit_bin::StretchedExpFit) -> f64| -> Vec<f64> {
        st.iter()
            .flat_map(|s| s.bin_fits.iter())
            .map(|b| b.fit.as_ref().map_or(f64::NAN, f))
            .collect()
    };
    let jks = joint(&|j| j.goodness.ks_distance);
    let jchi = joint(&|j| j.goodness.chi2_per_dof);
    let bks = bins(&|b| b.goodness.ks_distance);
    let bchi = bins(&|b| b.goodness.chi2_per_dof);
    vec![
        table_value(
            "joint fits: median KS distance",
            (Table::ParamsVsGamma, "ks_distance", Reduction::Median),
            median(jks.iter().copied()),
            "—",
        ),
        table_value(
            "joint fits: largest KS distance",
            (Table::ParamsVsGamma, "ks_distance", Reduction::Max),
            fin_max(jks.iter().copied()),
            "—",
        ),
        table_value(
            "joint fits: median χ²/dof",
            (Table::ParamsVsGamma, "chi2_per_dof", Reduction::Median),
            median(jchi.iter().copied()),
            "—",
        ),
        table_value(
            "joint fits: largest χ²/dof",
            (Table::ParamsVsGamma, "chi2_per_dof", Reduction::Max),
            fin_max(jchi.iter().copied()),
            "—",
        ),
        table_value(
            "per-bin fits: median KS distance",
            (Table::ParamsVsAlpha, "ks_distance", Reduction::Median),
            median(bks.iter().copied()),
            "—",
        ),
        table_value(
            "per-bin fits: median χ²/dof",
            (Table::ParamsVsAlpha, "chi2_per_dof", Reduction::Median),
            median(bchi.iter().copied()),
            "—",
        ),
        table_value(
            "per-bin fits: largest χ²/dof",
            (Table::ParamsVsAlpha, "chi2_per_dof", Reduction::Max),
            fin_max(bchi.iter().copied()),
            "—",
        ),
        summary_value(
            "fits that failed (all states)",
            "failed_fits",
            sm.failed_fits as f64,
            "—",
        ),
    ]
}

/// The text of `report.md` for `a`, with figures linked relative to `run_dir`.
pub fn report_markdown(a: &RunAnalysis, figures: &[FigureFiles], run_dir: &Path) -> String {
    let sm = tables::summary(a);
    let mut md = String::new();
    let _ = writeln!(md, "# softshear report: {}", run_dir.display());
    let _ = writeln!(md);
    let simple = a.protocol.rotating_frame();
    let _ = writeln!(
        md,
        "Quasi-static {} of {} frictional disks, {} stored states up to γ = {}, analysed as in Boberski, Shaebani & Wolf (arXiv:1409.7804){} \
         Tables are in `analysis/` (one CSV per figure and `summary.json`), figures in `figures/` (SVG, and PNG for quick viewing). \
         The states singled out by the figures are γ = {} (start), {} (middle of the τ/p rise, nearest to the fitted γ₀), {} (saturation, nearest to max(3γ₀, 0.01)) and {} (largest). \
         The paper's named states are γ = 0, 0.005, 0.01 and 0.015; softshear takes them from its own τ/p fit instead.",
        match a.protocol {
            ShearProtocol::SimpleShear => {
                "simple shear (Lees–Edwards cell, γ = k Δγ the accumulated tilt over L_y)"
            }
            ShearProtocol::Biaxial { .. } => {
                "biaxial compression at constant lateral stress (γ = k Δγ the axial strain 1 − L_y/L_y⁰)"
            }
            _ => "pure shear",
        },
        sm.disks,
        sm.states,
        format_value(sm.selected_gamma[3]),
        if simple {
            ", in each state's principal stress frame; the paper's values are for pure shear."
        } else if a.protocol.is_pure_shear() {
            "."
        } else {
            "; the paper's values are for pure shear."
        },
        format_value(sm.selected_gamma[0]),
        format_value(sm.selected_gamma[1]),
        format_value(sm.selected_gamma[2]),
        format_value(sm.selected_gamma[3]),
    );
    let _ = writeln!(md);
    let _ = writeln!(md, "## Measured values and the paper's");
    let _ = writeln!(md);
    let _ = writeln!(
        md,
        "Each value names where it is in the tables: a `summary.json` field, or `file.csv:column:reduction` over the finite values of a column (median = lower median). \
         The tanh fits are unweighted least squares (χ² is the residual sum of squares, so the rms residual is their goodness). \
         The per-bin fits are unbinned maximum likelihood, the joint fit is made by the estimator its rows name (docs/ab-estimators.md); KS is the Kolmogorov–Smirnov distance and χ²/dof the Pearson χ² on equal-count bins."
    );
    let _ = writeln!(md);
    let _ = writeln!(md, "| quantity | softshear | paper | source |");
    let _ = writeln!(md, "|---|---|---|---|");
    for r in report_values(a) {
        let _ = writeln!(
            md,
            "| {} | {} | {} | `{}` |",
            r.quantity.replace('|', "\\|"),
            format_value(r.value),
            r.paper,
            r.source.key()
        );
    }
    let _ = writeln!(md);
    write_comparison(&mut md, a, &sm);
    let _ = writeln!(md, "## Figures");
    let _ = writeln!(md);
    for f in figures {
        let rel = |p: &Path| p.strip_prefix(run_dir).unwrap_or(p).display().to_string();
        let _ = writeln!(md, "### {}", f.name);
        let _ = writeln!(md);
        let _ = writeln!(md, "![{}]({})", f.name, rel(&f.png));
        let _ = writeln!(md);
        let _ = writeln!(md, "{} ([SVG]({}))", f.caption, rel(&f.svg));
        let _ = writeln!(md);
    }
    write_conventions(&mut md, a);
    md
}

fn write_comparison(md: &mut String, a: &RunAnalysis, sm: &Summary) {
    let _ = writeln!(md, "### Reading the comparison");
    let _ = writeln!(md);
    if let Some(gamma) = sm.unjammed_at {
        let _ = writeln!(
            md,
            "- **The packing unjammed at γ = {}** (p < 10⁻³ p₀ or Z without rattlers < 3): every fit and saturation mean below uses the {} jammed states before it.",
            format_value(gamma),
            sm.jammed_states
        );
    }
    let c = &sm.criteria;
    if c.unknown < sm.states {
        let _ = writeln!(
            md,
            "- Relaxation: {} states met the relative criterion (max|F|/⟨f_n⟩ and max|T|/R/⟨f_n⟩ within the relaxer's tolerance), {} only the absolute force floor (forces at rounding level: counted unjammed, never fitted), {} had no contacts.",
            c.relative, c.force_floor, c.no_contacts
        );
    }
    for reason in &a.not_analysed {
        let _ = writeln!(md, "- **Not analysed:** {reason}.");
    }
    for reason in &sm.fit_failures {
        let _ = writeln!(md, "- **No value:** {reason}.");
    }
    if sm.delta_at_bound > 0 {
        let _ = writeln!(
            md,
            "- {} saturated states have δ at its lower bound (δ < 1 + {}) and are left out of the δ mean.",
            sm.delta_at_bound,
            forcestat::fit_joint::DELTA_BOUND_MARGIN
        );
    }
    if let Some(f) = &sm.stress_ratio_fit {
        let _ = writeln!(
            md,
            "- τ/p saturates at m = {} (paper 0.167) on a strain scale γ₀ = {} (paper 0.005).",
            format_value(f.m),
            format_value(f.gamma0)
        );
    }
    if let Some(f) = &sm.ab_fit {
        let _ = writeln!(
            md,
            "- a_b from the joint fits ({}) saturates at m = {} with n = {} (paper 0.51 and 124.5); its state-to-state scatter is r = {} times what its errors allow (docs/ab-estimators.md); the Fourier fits of the per-bin b give the cross-check in Fig. 5.",
            sm.ab_estimator,
            format_value(f.m),
            format_value(f.rate),
            format_value(sm.a_b_step_scatter_ratio)
        );
    }
    if let Some(f) = &sm.ab_mle_fit {
        let _ = writeln!(
            md,
            "- The free maximum-likelihood fit of the same contacts gives m = {} with n = {} and r = {}: its ν, b, w, δ and a_b trade off along a flat valley of the likelihood, so its a_b jumps between neighbouring states.",
            format_value(f.m),
            format_value(f.rate),
            format_value(sm.a_b_step_scatter_ratio_mle)
        );
    }
    let _ = writeln!(
        md,
        "- δ of the joint fit at saturation: {} (paper: below but near 2); a_t/a_n at saturation: {} (paper: about an order of magnitude below a_n).",
        format_value(sm.delta_saturated),
        format_value(sm.at_over_an_saturated)
    );
    let _ = writeln!(
        md,
        "- P(f̃_t) stays within an L1 distance of {} from the γ = 0 distribution over all states (paper: nearly invariant).",
        format_value(pft_max_l1_from_first(a))
    );
    if let Some(b) = a.states[sm.selected.saturated].b_fourier.as_ref() {
        let _ = writeln!(
            md,
            "- The Fourier fit of the per-bin b at saturation has χ²/dof = {} (not in the tables; from the same analysis).",
            format_value(b.chi2_per_dof)
        );
    }
    let _ = writeln!(md);
}

fn write_conventions(md: &mut String, a: &RunAnalysis) {
    let last = &a.states[a.selected().largest];
    let _ = writeln!(
        md,
        "## Where softshear departs from the paper's conventions"
    );
    let _ = writeln!(md);
    let _ = writeln!(
        md,
        "1. **Orientation origin and signs (Eqs. 1 and 5 conflict).** Eq. (1) puts the maxima of P(α) and f̄_n(α) at α = 0 with positive a, a_n, while Eq. (5) writes b(α) = b[1 − a_b cos 2α] with a_b > 0 peaked along the compression. \
         softshear measures α′ from {} for all binning and fits, fits with free phases, and reports magnitudes with phases: b(α′) = b[1 + a_b cos 2(α′ − θ_b)], a_b ≥ 0. \
         The anisotropies a, a_n, a_t of Fig. 1 are signed tensor anisotropies in the principal stress frame of each state (docs/physics.md §5.2).",
        if a.protocol.rotating_frame() {
            "each state's major principal stress axis (simple shear turns the principal axes; the paper's pure shear keeps them on y)"
        } else {
            "the compression axis (y)"
        }
    );
    let _ = writeln!(
        md,
        "2. **Sign of f̄_t(α).** The paper's f̄_t = a_t sin 2α lacks the conventional minus sign and depends on the unstated orientation of the tangent. softshear defines a_t through the tensor method, so that τ/p ≈ (a + a_n + a_t)/2; the largest deviation is tabulated above."
    );
    let _ = writeln!(
        md,
        "3. **The Bessel form, Eq. (7).** Its argument and 2π/N prefactor are right, but it drops the factor exp(−C cos² 2α), C = a_b² b²/(4w²), is not normalised, and needs δ = 2. \
         Fig. 2 shows it as printed (dotted) next to the exact δ = 2 series, both with the joint fit's ν, b, w, a_b; the dashed line is the fitted joint model (free δ) integrated numerically over α. \
         At the largest γ here C = {} and Eq. (7) integrates to {} times the joint normalisation.",
        last.bessel
            .as_ref()
            .map_or("n/a".into(), |b| format_value(b.dropped_coefficient)),
        last.bessel
            .as_ref()
            .map_or("n/a".into(), |b| format_value(b.paper_integral_over_norm)),
    );
    let _ = writeln!(
        md,
        "4. **Constraints.** The paper's ∬P = 1 and ∬fP = 1 hold for the joint distribution only; the joint fit imposes both exactly. A per-bin conditional fit has the bin's own mean f̄_n(α′) ≠ 1, so the per-bin fits (Figs. 3, 4) are unconstrained maximum likelihood. \
         The joint model implies its own fabric and a_n; Fig. 6 compares the implied a_n with the measured one."
    );
    let _ = writeln!(
        md,
        "5. **Minor.** 'Volume' is the cell area (kept constant); {}; the relaxation criterion adds a torque test to the paper's force test. \
         Histograms are on [0, π) folded orientations; multinomial σ assumes independent contacts and so underestimates the scatter of correlated force chains.",
        if a.protocol.rotating_frame() {
            "γ = k Δγ is the accumulated simple shear (the tilt over L_y; the cell flips to its Lees–Edwards equivalent when the tilt leaves [−L_x/2, L_x/2]), where the paper's pure shear has γ = (1 − a²)/(2a)"
        } else {
            "γ = (1 − a²)/(2a) with a = L_y/L_x decreasing from 1 (y is the compressed axis)"
        }
    );
    let _ = writeln!(md);
}
