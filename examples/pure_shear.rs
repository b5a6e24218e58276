//! The main job: random packing → isotropic compression → quasi-static pure
//! shear, storing every relaxed state.
//!
//! `cargo run --release --example pure_shear` runs the embedded default
//! (10 000 disks, about 1.5 minutes on two cores); `--paper` runs the paper's size
//! (20 000 disks). An interrupted run resumes from its output directory.

use std::path::PathBuf;
use std::time::Duration;

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use softshear::dem_relax::{DampedParams, FireInertia, FireParams};
use softshear::{CompressionRecord, Control, Observer, RelaxerChoice, RunConfig, ShearRecord};

/// Quasi-static pure shear of soft frictional disks (Boberski et al. protocol).
#[derive(Parser, Debug)]
#[command(version, about)]
struct Args {
    /// Number of disks [default: 10000, or 20000 with --paper].
    #[arg(short = 'n', long)]
    n: Option<usize>,
    /// The paper's size: 20 000 disks.
    #[arg(long)]
    paper: bool,
    /// Seed of the random packing.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Friction coefficient μ.
    #[arg(long, default_value_t = 0.5)]
    mu: f64,
    /// Stiffness ratio k_t/k_n.
    #[arg(long, default_value_t = 0.5)]
    kt_ratio: f64,
    /// Normal contact damping γ_n (γ_t = γ_n/2); used by the damped relaxer only.
    #[arg(long, default_value_t = 0.5)]
    damping: f64,
    /// Target mean overlap ⟨δ⟩/r̄ of the compression.
    #[arg(long, default_value_t = 1e-2)]
    target_overlap: f64,
    /// Largest shear strain γ_max.
    #[arg(long, default_value_t = 0.03)]
    gamma_max: f64,
    /// Shear strain step Δγ.
    #[arg(long, default_value_t = 5e-4)]
    dgamma: f64,
    /// Force-balance tolerance (max |F| and |T|/R relative to ⟨f_n⟩).
    #[arg(long, default_value_t = 1e-8)]
    tolerance: f64,
    /// Relaxer: `fire` or `damped`.
    #[arg(long, default_value = "fire")]
    relaxer: String,
    /// FIRE's inertia: `stiffness` (stiffness-scaled masses, fastest) or
    /// `own` (the disks' masses).
    #[arg(long, default_value = "stiffness")]
    fire_inertia: String,
    /// Worker threads (0 = all cores). Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Output directory [default: out/pure_shear_N<n>_s<seed>].
    #[arg(short, long)]
    out: Option<PathBuf>,
    /// Skip the simulation: analyse the states already in the output directory.
    #[arg(long)]
    analyse_only: bool,
}

struct Bars {
    compression: Option<ProgressBar>,
    shear: Option<ProgressBar>,
    target: f64,
    phi0: f64,
}

impl Observer for Bars {
    fn compression_start(&mut self, phi: f64, target: f64) {
        self.target = target;
        self.phi0 = phi;
        let bar = ProgressBar::new(1000);
        bar.set_style(
            ProgressStyle::with_template(
                "compress [{elapsed_precise}] {bar:30} ⟨δ⟩ progress {percent}% {msg}",
            )
            .expect("template"),
        );
        bar.set_message(format!("φ = {phi:.4}"));
        bar.enable_steady_tick(Duration::from_millis(500));
        self.compression = Some(bar);
    }
    fn compression_step(&mut self, r: &CompressionRecord) -> Control {
        let line = format!(
            "φ = {:.5}  p = {:.3e}  Z = {:.3}  ⟨δ⟩ = {:.3e}  it = {}{}",
            r.packing_fraction,
            r.pressure,
            r.z_without_rattlers,
            r.mean_overlap,
            r.iterations,
            if r.accepted {
                ""
            } else {
                "  (overshoot, undone)"
            }
        );
        if let Some(bar) = &self.compression {
            // Progress: φ towards random close packing (≈ 0.8) first, then
            // log ⟨δ⟩ from 1e-3·target to the target.
            let phi = ((r.packing_fraction - self.phi0) / (0.8 - self.phi0)).clamp(0.0, 1.0);
            let delta = if r.mean_overlap > 0.0 {
                ((r.mean_overlap / self.target).log10() / 3.0 + 1.0).clamp(0.0, 1.0)
            } else {
                0.0
            };
            bar.set_position((1000.0 * (0.7 * phi + 0.3 * delta)) as u64);
            if bar.is_hidden() {
                println!("compression step {}: {line}", r.step);
            } else {
                bar.set_message(line);
            }
        }
        Control::Continue
    }
    fn shear_start(&mut self, done: usize, total: usize) {
        if let Some(bar) = self.compression.take() {
            bar.finish();
        }
        let bar = ProgressBar::new(total as u64);
        bar.set_style(
            ProgressStyle::with_template(
                "shear    [{elapsed_precise}] {bar:30} {pos}/{len} states, ETA {eta}",
            )
            .expect("template"),
        );
        bar.set_position(done as u64);
        self.shear = Some(bar);
    }
    fn shear_state(&mut self, r: &ShearRecord) -> Control {
        let line = format!(
            "γ = {:.5}  p = {:.4e}  τ/p = {:.4}  Z = {:.3}  it = {:5}  residual = {:.1e}",
            r.gamma,
            r.pressure,
            r.stress_ratio,
            r.z_without_rattlers,
            r.iterations,
            r.residual_force.max(r.residual_torque)
        );
        match &self.shear {
            // A hidden bar (output not a terminal) would swallow the line.
            Some(bar) if !bar.is_hidden() => {
                bar.println(line);
                bar.inc(1);
            }
            Some(bar) => {
                println!("{line}");
                bar.inc(1);
            }
            None => println!("{line}"),
        }
        Control::Continue
    }
}

fn main() -> std::process::ExitCode {
    match main_inner() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn main_inner() -> Result<(), Box<dyn std::error::Error>> {
    let a = Args::parse();
    let mut config = if a.paper {
        RunConfig::paper()
    } else {
        RunConfig::default()
    };
    if let Some(n) = a.n {
        config.packing.n = n;
    }
    config.packing.seed = a.seed;
    config.contact.mu = a.mu;
    config.contact.kt_ratio = a.kt_ratio;
    config.contact.gamma_n = a.damping;
    config.contact.gamma_t = 0.5 * a.damping;
    config.compression.target_overlap = a.target_overlap;
    config.shear.gamma_max = a.gamma_max;
    config.shear.dgamma = a.dgamma;
    config.relaxer = match a.relaxer.as_str() {
        "fire" => RelaxerChoice::Fire(match a.fire_inertia.as_str() {
            "stiffness" => FireParams::default(),
            // α_start 0.25 as before the stiffness-scaled default: `own`
            // reproduces the runs of that FIRE.
            "own" => FireParams {
                inertia: FireInertia::PHYSICAL,
                alpha_start: 0.25,
                ..FireParams::default()
            },
            other => {
                return Err(format!("unknown FIRE inertia `{other}` (stiffness or own)").into());
            }
        }),
        "damped" => RelaxerChoice::Damped(DampedParams::default()),
        other => return Err(format!("unknown relaxer `{other}` (fire or damped)").into()),
    };
    config.relaxer.set_tolerance(a.tolerance);
    // The run itself executes on a pool thread, so that parallel loops
    // split or run inline without waking threads from outside the pool.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads)
        .build()?;
    let out = a.out.unwrap_or_else(|| {
        PathBuf::from(format!(
            "out/pure_shear_N{}_s{}",
            config.packing.n, config.packing.seed
        ))
    });
    println!(
        "softshear pure shear: {} disks, seed {}, output {}",
        config.packing.n,
        config.packing.seed,
        out.display()
    );
    let start = std::time::Instant::now();
    if !a.analyse_only {
        let mut bars = Bars {
            compression: None,
            shear: None,
            target: config.compression.target_overlap,
            phi0: config.packing.packing_fraction,
        };
        let n = pool.install(|| softshear::run(&config, &out, &mut bars))?;
        if let Some(bar) = bars.shear.take() {
            bar.finish();
        }
        println!(
            "{n} states in {} ({:.1} s)",
            out.display(),
            start.elapsed().as_secs_f64()
        );
    }
    let t = std::time::Instant::now();
    let analysis =
        pool.install(|| softshear::analyse_run(&out, &softshear::AnalysisOptions::default()))?;
    let written = softshear::write_report(&out, &analysis)?;
    println!(
        "analysis: {} tables in {} ({:.1} s)",
        written.tables.len(),
        out.join("analysis").display(),
        t.elapsed().as_secs_f64()
    );
    println!(
        "report: {} ({} figures in {})",
        written.report.display(),
        written.figures.len(),
        out.join("figures").display()
    );
    Ok(())
}
