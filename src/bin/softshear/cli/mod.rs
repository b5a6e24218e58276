//! The `softshear` command (feature `cli`): `softshear run` is the main
//! job, `softshear sweep …` plans, runs, schedules and merges sweeps. The
//! binary's own module, outside the library's API: `src/bin/softshear/`
//! calls [`main`], and `examples/pure_shear.rs` compiles this module too
//! and calls [`pure_shear_main`], the same options as `softshear run`.

/// `println!` that never panics: a failed write to standard output (a
/// full disk, a closed pipe) is remembered and reported when the command
/// ends ([`stdout_failure`]), and the work goes on.
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::cli::say_line(format_args!($($arg)*))
    };
}

mod analyse;
mod calibrate;
mod export;
mod progress;
mod run;
mod sweep;

use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

pub use analyse::AnalyseArgs;
pub use calibrate::CalibrateArgs;
pub use export::ExportArgs;
pub use run::RunArgs;
pub use sweep::SweepCommand;

/// Quasi-static DEM of sheared soft frictional disks, and the statistics of
/// their contact forces.
#[derive(Debug, Parser)]
#[command(name = "softshear", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run (or resume) the protocol: random packing, isotropic compression,
    /// quasi-static pure (or, with `--protocol simple-shear`, simple) shear,
    /// analysis, report.
    Run(RunArgs),
    /// Sweeps and ensembles over seeds and configuration fields.
    #[command(subcommand)]
    Sweep(SweepCommand),
    /// Write stored states as LAMMPS dumps (OVITO), VTU (ParaView), CSV or
    /// LAMMPS data files with their tangential history.
    Export(ExportArgs),
    /// Analyse contact data from a CSV file or a directory of them (forces,
    /// orientations, branch vectors): the run's tables, figures and report.
    Analyse(AnalyseArgs),
    /// Calibrate knobs of the configuration against a target table (the
    /// paper's by default): seed ensembles chosen by Bayesian optimisation,
    /// run locally or on Slurm, resumable (docs/calibration.md).
    Calibrate(CalibrateArgs),
}

/// Quasi-static pure shear of soft frictional disks (Boberski et al. protocol).
#[derive(Debug, Parser)]
#[command(name = "pure_shear", version, about)]
struct PureShear {
    #[command(flatten)]
    run: RunArgs,
}

/// The first failed write to standard output, if any.
static STDOUT_FAILURE: std::sync::Mutex<Option<std::io::Error>> = std::sync::Mutex::new(None);

/// Writes one line to standard output; see `say!`.
pub fn say_line(args: std::fmt::Arguments<'_>) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_fmt(args).and_then(|()| out.write_all(b"\n")) {
        let mut first = STDOUT_FAILURE.lock().unwrap_or_else(|p| p.into_inner());
        first.get_or_insert(e);
    }
}

/// Why standard output could not be written, if it could not (the flush
/// at the end included).
fn stdout_failure() -> Option<std::io::Error> {
    use std::io::Write;
    let flushed = std::io::stdout().lock().flush();
    let mut first = STDOUT_FAILURE.lock().unwrap_or_else(|p| p.into_inner());
    first.take().or(flushed.err())
}

fn exit(result: Result<(), Box<dyn std::error::Error>>) -> ExitCode {
    let failure = stdout_failure();
    match (result, failure) {
        (Ok(()), None) => ExitCode::SUCCESS,
        (Err(e), _) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
        (Ok(()), Some(e)) => {
            eprintln!("error: cannot write to standard output: {e}");
            ExitCode::FAILURE
        }
    }
}

/// `softshear` with the process's arguments (the binary's entry; the
/// example compiles it unused).
#[allow(dead_code)]
pub fn main() -> ExitCode {
    let matches = Cli::command().get_matches();
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(c) => c,
        Err(e) => e.exit(),
    };
    exit(match &cli.command {
        Command::Run(a) => {
            let m = matches
                .subcommand_matches("run")
                .expect("the run subcommand");
            run::execute(a, m)
        }
        Command::Sweep(s) => sweep::execute(s),
        Command::Export(a) => export::execute(a),
        Command::Analyse(a) => analyse::execute(a),
        Command::Calibrate(a) => calibrate::execute(a),
    })
}

/// `softshear run` as a program of its own (`examples/pure_shear.rs`; the
/// binary compiles it unused).
#[allow(dead_code)]
pub fn pure_shear_main() -> ExitCode {
    let matches = PureShear::command().get_matches();
    let args = match PureShear::from_arg_matches(&matches) {
        Ok(a) => a,
        Err(e) => e.exit(),
    };
    exit(run::execute(&args.run, &matches))
}
