//! `softshear export`: stored states out to OVITO, ParaView, Python and LAMMPS.

use std::ops::RangeInclusive;
use std::path::PathBuf;

use clap::{Args, ValueEnum};

use softshear::export::{ExportFormat, export_ranges};

/// The options of `softshear export`.
#[derive(Debug, Clone, Args)]
pub struct ExportArgs {
    /// The run directory.
    pub run_dir: PathBuf,
    /// Which states: `all`, or state numbers and ranges such as `0,10,20-30`.
    #[arg(long, default_value = "all")]
    pub states: String,
    /// The format (see `softshear::export` for the files of each).
    #[arg(long, value_enum)]
    pub format: ExportFormat,
    /// Output directory [default: RUN_DIR/export/FORMAT].
    #[arg(short, long)]
    pub out: Option<PathBuf>,
}

/// Parses `all` (None) or a list of numbers and inclusive ranges (kept as
/// ranges: a range is checked against the stored states before it is
/// expanded, [`export_ranges`]).
pub fn parse_states(text: &str) -> Result<Option<Vec<RangeInclusive<usize>>>, String> {
    if text.trim() == "all" {
        return Ok(None);
    }
    let mut out = Vec::new();
    for part in text.split(',').map(str::trim) {
        let bad = || format!("--states: `{part}` is not a state number or a range a-b");
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b): (usize, usize) = (
                    a.trim().parse().map_err(|_| bad())?,
                    b.trim().parse().map_err(|_| bad())?,
                );
                if a > b {
                    return Err(bad());
                }
                out.push(a..=b);
            }
            None => {
                let k = part.parse().map_err(|_| bad())?;
                out.push(k..=k);
            }
        }
    }
    Ok(Some(out))
}

/// Runs `softshear export`.
pub fn execute(args: &ExportArgs) -> Result<(), Box<dyn std::error::Error>> {
    let states = parse_states(&args.states)?;
    let format = args
        .format
        .to_possible_value()
        .expect("no format is skipped");
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| args.run_dir.join("export").join(format.get_name()));
    let files = export_ranges(&args.run_dir, states.as_deref(), args.format, &out)?;
    say!("{} files in {}", files.len(), out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::parse_states;

    #[test]
    fn state_lists_and_ranges() {
        assert_eq!(parse_states("all").unwrap(), None);
        let ranges = parse_states("0, 3,5-7").unwrap().unwrap();
        let states: Vec<usize> = ranges.into_iter().flatten().collect();
        assert_eq!(states, vec![0, 3, 5, 6, 7]);
        assert!(parse_states("7-5").unwrap_err().contains("7-5"));
        assert!(parse_states("x").is_err());
    }
}
