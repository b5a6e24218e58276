//! `softshear calibrate`: the calibration of a spec, locally or on Slurm.

use std::path::PathBuf;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use super::sweep::SbatchArgs;
use softshear::calibrate::{CalibrationSpec, Launcher, Progress, calibrate};
use softshear::sweep::LocalOptions;

type CliResult = Result<(), Box<dyn std::error::Error>>;

/// Options of `softshear calibrate`.
#[derive(Debug, Clone, Args)]
pub struct CalibrateArgs {
    /// The calibration spec (TOML or JSON: base, knobs, seeds, target,
    /// budget, batch; docs/calibration.md).
    pub spec: PathBuf,
    /// The calibration directory (created; the same command resumes it).
    #[arg(long)]
    pub out: PathBuf,
    /// Tasks (seeds) at a time on this machine.
    #[arg(short = 'j', long, default_value_t = 2)]
    pub jobs: usize,
    /// Threads in all on this machine (0: every core), shared by the tasks.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Run every round as Slurm job arrays (one per evaluation) and wait
    /// for them, instead of running locally.
    #[arg(long)]
    pub slurm: bool,
    /// Seconds between looks at the Slurm tasks.
    #[arg(long, default_value_t = 30.0)]
    pub poll: f64,
    /// The Slurm job arrays' resources and setup (with --slurm).
    #[command(flatten)]
    pub sbatch: SbatchArgs,
}

impl CalibrateArgs {
    fn launcher(&self) -> std::io::Result<Launcher> {
        if !self.slurm {
            return Ok(Launcher::Local(LocalOptions {
                jobs: self.jobs.max(1),
                threads: self.threads,
            }));
        }
        Ok(Launcher::Slurm {
            sbatch: self.sbatch.options(true)?,
            poll: self.poll,
        })
    }
}

/// Runs `softshear calibrate`.
pub fn execute(a: &CalibrateArgs) -> CliResult {
    let spec = CalibrationSpec::load(&a.spec)?;
    let launcher = a.launcher()?;
    say!(
        "calibrating {} knobs over {} evaluations ({} seeds each, {} per round, {} in the \
         initial design) into {}",
        spec.knobs.len(),
        spec.budget,
        spec.seeds.len(),
        spec.batch,
        spec.initial_design(),
        a.out.display()
    );
    let bar = ProgressBar::new(spec.budget as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "calibrate [{elapsed_precise}] {bar:30} {pos}/{len} evaluations, best D {msg}, ETA {eta}",
        )
        .expect("template"),
    );
    let best = std::sync::Mutex::new(f64::INFINITY);
    let line = |s: String| {
        if bar.is_hidden() {
            say!("{s}");
        } else {
            bar.println(s);
        }
    };
    let start = std::time::Instant::now();
    let evals = calibrate(&spec, &a.out, &launcher, &|p| match p {
        Progress::Round { evaluations } => line(format!(
            "round: evaluations {}–{}",
            evaluations.start,
            evaluations.end - 1
        )),
        Progress::Task {
            evaluation,
            message,
        } => line(format!("  evaluation {evaluation}: {message}")),
        Progress::Evaluated(e) => {
            let values: Vec<String> = spec
                .knobs
                .iter()
                .zip(&e.values)
                .map(|(k, v)| format!("{} = {}", k.field, softshear::sweep::value_text(v)))
                .collect();
            line(format!(
                "evaluation {}: {} → D = {:.4} ± {:.4}",
                e.index,
                values.join(", "),
                e.distance,
                e.distance_err
            ));
            let mut b = best.lock().unwrap_or_else(|p| p.into_inner());
            if e.distance < *b {
                *b = e.distance;
            }
            bar.set_message(format!("{:.4}", *b));
            bar.inc(1);
        }
    })?;
    bar.finish();
    let b = softshear::calibrate::best(&evals);
    say!(
        "{} evaluations in {:.0} s; best: evaluation {} (D = {:.4}): {}",
        evals.len(),
        start.elapsed().as_secs_f64(),
        b.map_or(0, |b| b.index),
        b.map_or(f64::NAN, |b| b.distance),
        a.out.join("best.toml").display()
    );
    Ok(())
}
