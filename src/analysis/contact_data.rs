//! Anyone's contact data through the paper's analysis (`softshear analyse`).
//!
//! Input: one CSV file of contacts (one state) or a directory of them (a
//! series), in the format of [`forcestat::csv::read_csv`] (`f_n`, `f_t`, `alpha`
//! or `alpha_deg`, and the branch vector `l_x`, `l_y`, which gives the
//! stress tensor σ = (1/A) Σ_c F ⊗ l and so the principal frame of the
//! tensor anisotropies). Optional columns: `gamma` (the state's strain),
//! `overlap` (its mean is reported) and `sliding` (0/1; the sliding
//! fraction). The strain of a file is its `gamma` column (one value) or a
//! number after `gamma` in its name (`contacts_gamma0.005.csv`,
//! `gamma=0.01.csv`); a series is ordered by strain. The CSV files
//! `softshear export --format csv` writes are read as they are.
//!
//! What a simulation knows and contact data may not: the cell area A (give
//! it for absolute stresses; τ/p and every anisotropy are independent of
//! it) and the number of disks (give it for Z = 2 N_c/N; Z without rattlers
//! needs the disks and is not reported). The jamming criterion then uses
//! the pressure alone. Orientations are measured from the y axis (the
//! compression axis of pure shear) unless the data are said to come from
//! simple shear ([`ContactDataOptions::protocol`]), whose states are
//! analysed in their own principal stress frames.

use std::path::{Path, PathBuf};

use dem_core::observables::Stress;

use crate::analysis::pipeline::{
    AnalysisOptions, RunAnalysis, StateContacts, analyse_contacts_keeping_input, analyse_series,
};
use crate::error::{Error, Result};
use crate::simulation::shear::ShearProtocol;

/// What contact data leave open.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactDataOptions {
    /// Area A of the sample (default 1: stresses are then σ·A).
    pub area: Option<f64>,
    /// Number of particles (for the coordination number Z).
    pub particles: Option<usize>,
    /// The shear that made the states, which sets the direction
    /// orientations are measured from (default pure shear: the y axis;
    /// simple shear: each state's major principal stress axis).
    pub protocol: ShearProtocol,
}

fn data_error(path: &Path, message: impl Into<String>) -> Error {
    Error::ContactData {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// The number after `gamma` in a file name, if any.
///
/// ```
/// use softshear::contact_data::gamma_from_name;
/// assert_eq!(gamma_from_name("contacts_gamma0.005.csv"), Some(0.005));
/// assert_eq!(gamma_from_name("run3_gamma=1e-3.csv"), Some(1e-3));
/// assert_eq!(gamma_from_name("contacts_0004.csv"), None);
/// ```
pub fn gamma_from_name(name: &str) -> Option<f64> {
    let at = name.find("gamma")? + "gamma".len();
    let rest = name[at..].trim_start_matches(['_', '=', '-']);
    let end = rest
        .char_indices()
        .find(|&(i, c)| {
            !(c.is_ascii_digit()
                || c == '.'
                || ((c == 'e' || c == 'E') && i > 0)
                || ((c == '-' || c == '+') && rest[..i].ends_with(['e', 'E'])))
        })
        .map_or(rest.len(), |(i, _)| i);
    let number = rest[..end].trim_end_matches('.');
    number.parse().ok()
}

/// Reads one state's contacts from a CSV file.
pub fn read_state(path: &Path, step: usize, opt: &ContactDataOptions) -> Result<StateContacts> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let (set, extra) = forcestat::csv::read_csv_with(file, &["gamma", "overlap", "sliding"])
        .map_err(|e| data_error(path, e.to_string()))?;
    let [gamma_col, overlap, sliding] = [&extra[0], &extra[1], &extra[2]];
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    let gamma = match gamma_col {
        Some(g) => {
            let first = g.first().copied().unwrap_or(0.0);
            if g.iter().any(|&v| v != first) {
                return Err(data_error(
                    path,
                    "column `gamma` holds more than one value: one file is one state",
                ));
            }
            first
        }
        None => gamma_from_name(&name).unwrap_or(0.0),
    };
    if set.is_empty() {
        return Err(data_error(
            path,
            "holds a header and no rows: there are no contacts to analyse",
        ));
    }
    if set.branch().is_none() {
        return Err(data_error(
            path,
            "columns `l_x`, `l_y` (branch vectors) are needed for the stress tensor",
        ));
    }
    let area = opt.area.unwrap_or(1.0);
    let tensor = set
        .stress_tensor(area)
        .map_err(|e| data_error(path, e.to_string()))?;
    let mean = |v: &Option<Vec<f64>>| {
        v.as_ref()
            .filter(|v| !v.is_empty())
            .map_or(f64::NAN, |v| v.iter().sum::<f64>() / v.len() as f64)
    };
    let z = opt
        .particles
        .map_or(f64::NAN, |n| 2.0 * set.len() as f64 / n as f64);
    Ok(StateContacts {
        step,
        gamma,
        set,
        stress: Stress::from_tensor(tensor),
        z: [z, f64::NAN],
        mean_overlap: mean(overlap),
        sliding_fraction: mean(sliding),
        protocol: opt.protocol,
        fractional_positions: None,
    })
}

/// The CSV files of `input` (itself if a file), ordered by strain.
fn inputs(input: &Path) -> Result<Vec<PathBuf>> {
    if input.is_file() {
        return Ok(vec![input.to_path_buf()]);
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(input)
        .map_err(|e| Error::io(input, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|e| e == "csv")
                && !p
                    .file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with("disks_"))
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(data_error(
            input,
            "no .csv files of contacts in the directory",
        ));
    }
    Ok(files)
}

/// Analyses the contact data in `input` (a CSV file or a directory of
/// them) as a run of states, in strain order.
pub fn analyse_contact_data(
    input: &Path,
    opt: &ContactDataOptions,
    analysis: &AnalysisOptions,
) -> Result<RunAnalysis> {
    let files = inputs(input)?;
    let mut states: Vec<StateContacts> = files
        .iter()
        .enumerate()
        .map(|(k, p)| read_state(p, k, opt))
        .collect::<Result<_>>()?;
    states.sort_by(|a, b| a.gamma.total_cmp(&b.gamma));
    if files.len() > 1 && states.windows(2).any(|w| w[0].gamma == w[1].gamma) {
        return Err(data_error(
            input,
            "two files have the same strain: give each a `gamma` column or `gamma<value>` in its name",
        ));
    }
    let (analysed, inputs): (Vec<_>, Vec<_>) = states
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let (mut a, input) = analyse_contacts_keeping_input(s, analysis)?;
            a.step = k;
            Ok((a, input))
        })
        .collect::<Result<Vec<_>>>()?
        .into_iter()
        .unzip();
    let mut run = analyse_series(analysed, &inputs, opt.particles.unwrap_or(0), analysis);
    run.protocol = opt.protocol;
    Ok(run)
}
