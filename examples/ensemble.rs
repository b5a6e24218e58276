//! Ensemble mode: the pure-shear protocol for several seeds, analysed and
//! pooled with seed-to-seed error bars.
//!
//! `cargo run --release --example ensemble -- --seeds 1,2,3 -n 2000` writes
//! each run to `<out>/seed_<s>` (resumable, like `pure_shear`) and the pooled
//! tables to `<out>/ensemble.csv` and `<out>/ensemble.json`.

use std::path::PathBuf;

use clap::Parser;
use softshear::{AnalysisOptions, RunConfig, Silent, analyse_run, ensemble};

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
    /// Output directory.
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
    let pool = rayon::ThreadPoolBuilder::new().build()?;
    let mut runs = Vec::new();
    for &seed in &a.seeds {
        let mut config = RunConfig::default();
        config.packing.n = a.n;
        config.packing.seed = seed;
        config.shear.gamma_max = a.gamma_max;
        config.shear.dgamma = a.dgamma;
        let dir = a.out.join(format!("seed_{seed}"));
        let t = std::time::Instant::now();
        let states = pool.install(|| softshear::run(&config, &dir, &mut Silent))?;
        let analysis = pool.install(|| analyse_run(&dir, &AnalysisOptions::default()))?;
        softshear::tables::write_tables(&analysis, &dir.join("analysis"))?;
        println!(
            "seed {seed}: {states} states, τ/p fit m = {:.4}, {:.1} s",
            analysis.stress_ratio_fit.as_ref().map_or(f64::NAN, |f| f.m),
            t.elapsed().as_secs_f64()
        );
        runs.push(analysis);
    }
    let e = ensemble::pool(&runs)?;
    ensemble::write_ensemble(&e, &a.out)?;
    if let Some(f) = &e.stress_ratio_fit {
        println!(
            "ensemble of {}: τ/p = ({:.4} ± {:.4}) tanh(γ/({:.5} ± {:.5}))",
            e.seeds, f.m, f.m_err, f.gamma0, f.gamma0_err
        );
    }
    if let Some(f) = &e.ab_fit {
        println!(
            "ensemble of {}: a_b = ({:.4} ± {:.4}) tanh(({:.1} ± {:.1}) γ)",
            e.seeds, f.m, f.m_err, f.rate, f.rate_err
        );
    }
    println!("pooled tables in {}", a.out.display());
    Ok(())
}
