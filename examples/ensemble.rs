//! Ensemble mode: the pure-shear protocol for several seeds, as a sweep
//! over seeds, pooled with seed-to-seed error bars.
//!
//! `cargo run --release --example ensemble -- --seeds 1,2,3 -n 2000` plans
//! the sweep into `<out>` (default `out/ensemble`), runs its tasks here
//! (resumable, like `pure_shear`) and merges them into `<out>/merged/`. The
//! same with the command: `softshear sweep plan`, `sweep local`, `sweep
//! merge` (see docs/cluster.md for clusters).

use std::path::PathBuf;

use clap::Parser;
use softshear::sweep::{LocalOptions, SweepPlan, SweepSpec, merge_sweep, run_local};

/// Several seeds of the pure-shear protocol, pooled.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Args {
    /// Seeds, comma separated.
    #[arg(long, value_delimiter = ',', default_values_t = [1u64, 2, 3])]
    seeds: Vec<u64>,
    /// Number of disks per packing.
    #[arg(short = 'n', long, default_value_t = 2000)]
    n: usize,
    /// Largest shear strain.
    #[arg(long, default_value_t = 0.03)]
    gamma_max: f64,
    /// Strain step.
    #[arg(long, default_value_t = 5e-4)]
    dgamma: f64,
    /// Runs at a time (the cores are split between them).
    #[arg(short = 'j', long, default_value_t = 1)]
    jobs: usize,
    /// Output directory (the sweep directory).
    #[arg(short, long, default_value = "out/ensemble")]
    out: PathBuf,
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
    let base = serde_json::json!({
        "packing": { "n": a.n },
        "shear": { "gamma_max": a.gamma_max, "dgamma": a.dgamma },
    });
    let spec = SweepSpec {
        base: base.as_object().cloned().unwrap_or_default(),
        seeds: a.seeds.clone(),
        ..SweepSpec::default()
    };
    let plan = SweepPlan::new(spec, "the ensemble's options".as_ref())?;
    plan.write(&a.out)?;
    let opt = LocalOptions {
        jobs: a.jobs,
        threads: 0,
    };
    let report = run_local(&a.out, opt, &|i, out| match out {
        Ok(o) => println!(
            "seed {}: τ/p fit m = {:.4}, {:.1} s",
            plan.tasks[i].seed,
            o.result().numbers.fits.m,
            o.result().wall_time_s
        ),
        Err(e) => eprintln!("seed {}: error: {e}", plan.tasks[i].seed),
    })?;
    if !report.failed.is_empty() {
        return Err(format!("{} runs failed", report.failed.len()).into());
    }
    let merged = merge_sweep(&a.out)?;
    let p = &merged.summary.points[0];
    let show = |name: &str| {
        let n = p
            .numbers
            .iter()
            .find(|n| n.name == name)
            .expect("a pooled number");
        format!(
            "{:.5} ± {:.5}",
            n.mean.unwrap_or(f64::NAN),
            n.error.unwrap_or(f64::NAN)
        )
    };
    println!(
        "ensemble of {} seeds (means ± seed-to-seed standard errors of each run's fits):",
        p.seeds_done
    );
    println!(
        "  τ/p = m tanh(γ/γ₀): m = {}, γ₀ = {}",
        show("m"),
        show("gamma0")
    );
    println!(
        "  a_b = m tanh(nγ):   m = {}, n = {}",
        show("ab_m"),
        show("ab_n")
    );
    println!("  a_t/a_n = {}, δ = {}", show("at_over_an"), show("delta"));
    println!("pooled tables in {}", a.out.join("merged").display());
    Ok(())
}
