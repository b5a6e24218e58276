//! What an analysed run writes: the tables, and with the feature
//! `figures` the figures and the report.

use std::path::Path;

use crate::analysis::pipeline::{AnalysisOptions, RunAnalysis, analyse_run};
use crate::error::Result;
use crate::store::RunDir;

/// Writes what an analysed run produces into `run_dir`: the tables
/// (`analysis/`), and with the default feature `figures` also the figures
/// (`figures/`) and `report.md` ([`crate::report::write_report`]).
pub fn write_results(run_dir: &Path, analysis: &RunAnalysis) -> Result<()> {
    #[cfg(feature = "figures")]
    crate::presentation::report::write_report(run_dir, analysis)?;
    #[cfg(not(feature = "figures"))]
    crate::analysis::tables::write_tables(analysis, &run_dir.join("analysis"))?;
    Ok(())
}

/// Analyses the run in `run_dir` ([`analyse_run`]) and writes its results
/// ([`write_results`]) holding the run's lock from the first state read
/// to the last file written, as `softshear run --analyse-only` does: a
/// directory another process runs or analyses is refused
/// ([`crate::Error::Locked`]).
pub fn analyse_and_write(run_dir: &Path, options: &AnalysisOptions) -> Result<RunAnalysis> {
    let _lock = RunDir::new(run_dir).lock()?;
    let analysis = analyse_run(run_dir, options)?;
    write_results(run_dir, &analysis)?;
    Ok(analysis)
}
