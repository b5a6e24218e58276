//! `softshear analyse`: the paper's analysis of anyone's contact data.

use std::path::PathBuf;

use clap::Args;

use super::run::ProtocolKind;
use softshear::contact_data::{ContactDataOptions, analyse_contact_data};

/// The options of `softshear analyse`.
#[derive(Debug, Clone, Args)]
pub struct AnalyseArgs {
    /// A CSV file of contacts (one state) or a directory of them (a series;
    /// see `softshear::contact_data` for the columns).
    pub input: PathBuf,
    /// Angular bins of the per-bin fits.
    #[arg(long, default_value_t = softshear::AnalysisOptions::default().angular_bins)]
    pub bins: usize,
    /// Area of the sample, for absolute stresses [default: 1].
    #[arg(long)]
    pub area: Option<f64>,
    /// Number of particles, for the coordination number.
    #[arg(long)]
    pub particles: Option<usize>,
    /// The shear that made the states: `pure-shear` measures orientations
    /// from the y axis, `simple-shear` from each state's major principal
    /// stress axis [default: pure-shear].
    #[arg(long, value_enum, default_value_t = ProtocolKind::PureShear)]
    pub protocol: ProtocolKind,
    /// Output directory for tables, figures and report [default: INPUT.analysis].
    #[arg(short, long)]
    pub out: Option<PathBuf>,
    /// The joint fit's estimator (docs/ab-estimators.md): `binned-lsq`,
    /// `mle`, `fixed-delta=<δ>` or `shared-shape` (ν and δ shared by the
    /// states of a directory of files).
    #[arg(long, default_value_t = softshear::AnalysisOptions::default().ab_estimator)]
    pub ab_estimator: forcestat::fit_joint::JointEstimator,
}

/// Runs `softshear analyse`.
pub fn execute(args: &AnalyseArgs) -> Result<(), Box<dyn std::error::Error>> {
    let options = softshear::AnalysisOptions {
        angular_bins: args.bins,
        ab_estimator: args.ab_estimator,
        ..Default::default()
    };
    let data = ContactDataOptions {
        area: args.area,
        particles: args.particles,
        protocol: args.protocol.into(),
    };
    let analysis = analyse_contact_data(&args.input, &data, &options)?;
    let out = args.out.clone().unwrap_or_else(|| {
        let mut name = args.input.file_name().unwrap_or_default().to_os_string();
        name.push(".analysis");
        args.input.with_file_name(name)
    });
    let files = softshear::report::write_report(&out, &analysis)?;
    say!(
        "{} states analysed: {} tables, {} figures, {}",
        analysis.states.len(),
        files.tables.len(),
        files.figures.len(),
        files.report.display()
    );
    Ok(())
}
