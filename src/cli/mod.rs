//! The `softshear` command (feature `cli`): `softshear run` is the main
//! job, `softshear sweep …` plans, runs, schedules and merges sweeps.
//! `examples/pure_shear.rs` is [`pure_shear_main`], the same options as
//! `softshear run`.

mod analyse;
mod export;
mod progress;
mod run;
mod sweep;

use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

pub use analyse::AnalyseArgs;
pub use export::ExportArgs;
pub use progress::Bars;
pub use run::{InertiaKind, RelaxerKind, RunArgs};
pub use sweep::{SlurmArgs, SweepCommand};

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
    /// quasi-static pure shear, analysis, report.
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
}

/// Quasi-static pure shear of soft frictional disks (Boberski et al. protocol).
#[derive(Debug, Parser)]
#[command(name = "pure_shear", version, about)]
struct PureShear {
    #[command(flatten)]
    run: RunArgs,
}

fn exit(result: Result<(), Box<dyn std::error::Error>>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// `softshear` with the process's arguments.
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
    })
}

/// `softshear run` as a program of its own (`examples/pure_shear.rs`).
pub fn pure_shear_main() -> ExitCode {
    let matches = PureShear::command().get_matches();
    let args = match PureShear::from_arg_matches(&matches) {
        Ok(a) => a,
        Err(e) => e.exit(),
    };
    exit(run::execute(&args.run, &matches))
}
