//! The a_b estimator study (docs/ab-estimators.md): every joint-fit
//! estimator of forcestat on the stored states of one or more runs, with
//! the step scatter ratio r of a_b(γ) for γ ≥ 0.01, a_b's saturation, the
//! correlation matrix and the profile likelihood of a_b at one saturated
//! state, and, given several runs (a seed ensemble), the seed-to-seed
//! scatter of a_b against the reported errors.
//!
//! ```sh
//! cargo run --release --example ab_estimators -- RUN_DIR [RUN_DIR …] > study.md
//! ```

use std::path::PathBuf;
use std::time::Instant;

use softshear::forcestat::fit_joint::{
    JointEstimator, JointFit, JointFitOptions, StepScatter, fit_joint_series, profile_a_b,
};
use softshear::forcestat::histogram::AngularBinning;
use softshear::forcestat::tanh_fit::fit_tanh;
use softshear::store::RunDir;
use softshear::{AnalysisOptions, JointInput, StateContacts};

/// γ from which a_b is saturated enough for the scatter measures.
const GAMMA_SCATTER: f64 = 0.01;
/// The state whose correlations and profile are shown.
const GAMMA_SHOWN: f64 = 0.02;

struct Run {
    dir: PathBuf,
    gamma: Vec<f64>,
    inputs: Vec<JointInput>,
}

fn load(dir: PathBuf, blocks: usize) -> softshear::Result<Run> {
    let store = RunDir::new(&dir);
    let mut gamma = Vec::new();
    let mut inputs = Vec::new();
    for k in store.checked_series()? {
        let snap = store.load_state(k)?;
        let contacts = StateContacts::of_snapshot(&snap)?;
        gamma.push(contacts.gamma);
        inputs.push(contacts.joint_input(blocks)?);
    }
    Ok(Run { dir, gamma, inputs })
}

fn options() -> JointFitOptions {
    let bins = AnalysisOptions::default().angular_bins;
    JointFitOptions {
        target_mean: Some(1.0),
        alpha_binning: AngularBinning {
            bins,
            offset: softshear::forcestat::sample::fold_angle(
                -std::f64::consts::PI / (2.0 * bins as f64),
            ),
        },
        ..Default::default()
    }
}

fn scatter(run: &Run, fits: &[JointFit], err: impl Fn(&JointFit) -> f64) -> Option<StepScatter> {
    let (v, e): (Vec<f64>, Vec<f64>) = run
        .gamma
        .iter()
        .zip(fits)
        .filter(|(g, _)| **g >= GAMMA_SCATTER - 1e-12)
        .map(|(_, f)| (f.params.a_b, err(f)))
        .unzip();
    StepScatter::of(&v, &e)
}

/// The estimators studied: `AB_ESTIMATORS` (comma-separated names), or all.
fn estimators() -> Vec<JointEstimator> {
    match std::env::var("AB_ESTIMATORS") {
        Ok(v) => v
            .split(',')
            .map(|s| s.parse().expect("an estimator name"))
            .collect(),
        Err(_) => JointEstimator::ALL.to_vec(),
    }
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn main() -> softshear::Result<()> {
    let dirs: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    if dirs.is_empty() {
        eprintln!("usage: ab_estimators RUN_DIR [RUN_DIR …]");
        std::process::exit(2);
    }
    let blocks = AnalysisOptions::default().error_blocks;
    let runs: Vec<Run> = dirs
        .into_iter()
        .map(|d| load(d, blocks))
        .collect::<softshear::Result<_>>()?;
    let opt = options();
    println!("# a_b estimators on {} run(s)\n", runs.len());
    println!(
        "Errors: cluster-robust sandwich over {blocks} × {blocks} spatial blocks (σ), and the inverse Hessian (σ_H). r = rms(Δa_b)/(√2 rms σ) over successive states with γ ≥ {GAMMA_SCATTER}; r_H with σ_H. Saturation: the mean a_b over γ ≥ {GAMMA_SCATTER}, and m, n of a_b = m tanh(nγ) over every state.\n"
    );
    // Per estimator and run: the fits.
    let mut all: Vec<Vec<Vec<JointFit>>> = Vec::new();
    for est in estimators() {
        let mut per_run = Vec::new();
        for run in &runs {
            let samples: Vec<_> = run.inputs.iter().map(JointInput::sample).collect();
            let t = Instant::now();
            let fits = fit_joint_series(&samples, est, &opt).map_err(softshear::Error::from)?;
            eprintln!(
                "{est} on {}: {:.1} s",
                run.dir.display(),
                t.elapsed().as_secs_f64()
            );
            for f in fits.iter().step_by(10) {
                eprintln!(
                    "  {} iterations, converged {}: {}",
                    f.iterations, f.converged, f.termination
                );
            }
            per_run.push(fits);
        }
        all.push(per_run);
    }
    println!("| estimator | run | r | r_H | rms Δa_b | rms σ | rms σ_H | a_b saturation | m | n |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (est, per_run) in estimators().iter().zip(&all) {
        for (run, fits) in runs.iter().zip(per_run) {
            let s = scatter(run, fits, |f| f.errors.a_b);
            let sh = scatter(run, fits, |f| f.hessian_errors.a_b);
            let sat: Vec<f64> = run
                .gamma
                .iter()
                .zip(fits)
                .filter(|(g, _)| **g >= GAMMA_SCATTER - 1e-12)
                .map(|(_, f)| f.params.a_b)
                .collect();
            let ab: Vec<f64> = fits.iter().map(|f| f.params.a_b).collect();
            let tanh = fit_tanh(&run.gamma, &ab, None).ok();
            let fmt = |v: Option<f64>| v.map_or("—".into(), |v| format!("{v:.3}"));
            println!(
                "| {est} | {} | {} | {} | {} | {} | {} | {:.3} | {} | {} |",
                run.dir.display(),
                fmt(s.map(|s| s.ratio)),
                fmt(sh.map(|s| s.ratio)),
                fmt(s.map(|s| s.rms_step)),
                fmt(s.map(|s| s.rms_error)),
                fmt(sh.map(|s| s.rms_error)),
                mean(&sat),
                fmt(tanh.map(|t| t.m)),
                fmt(tanh.map(|t| t.rate)),
            );
        }
    }
    if runs.len() > 1 {
        println!("\n## Seed ensemble: scatter across runs against the reported errors\n");
        println!(
            "For every state index with γ ≥ {GAMMA_SCATTER}: the standard deviation of a_b across the runs, against the rms of their reported σ (and σ_H); the table gives the rms over those states.\n"
        );
        println!("| estimator | seed-to-seed sd of a_b | rms σ | sd/σ | rms σ_H | sd/σ_H |");
        println!("|---|---|---|---|---|---|");
        for (est, per_run) in estimators().iter().zip(&all) {
            let states = runs.iter().map(|r| r.gamma.len()).min().unwrap_or(0);
            let (mut sd2, mut e2, mut h2, mut count) = (0.0, 0.0, 0.0, 0.0);
            for k in 0..states {
                if runs[0].gamma[k] < GAMMA_SCATTER - 1e-12 {
                    continue;
                }
                let v: Vec<f64> = per_run.iter().map(|f| f[k].params.a_b).collect();
                let m = mean(&v);
                sd2 += v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
                e2 += mean(
                    &per_run
                        .iter()
                        .map(|f| f[k].errors.a_b.powi(2))
                        .collect::<Vec<_>>(),
                );
                h2 += mean(
                    &per_run
                        .iter()
                        .map(|f| f[k].hessian_errors.a_b.powi(2))
                        .collect::<Vec<_>>(),
                );
                count += 1.0;
            }
            let (sd, e, h) = (
                (sd2 / count).sqrt(),
                (e2 / count).sqrt(),
                (h2 / count).sqrt(),
            );
            println!(
                "| {est} | {sd:.4} | {e:.4} | {:.2} | {h:.4} | {:.2} |",
                sd / e,
                sd / h
            );
        }
    }
    let run = &runs[0];
    let k = (0..run.gamma.len())
        .min_by(|&a, &b| {
            (run.gamma[a] - GAMMA_SHOWN)
                .abs()
                .total_cmp(&(run.gamma[b] - GAMMA_SHOWN).abs())
        })
        .unwrap_or(0);
    println!("\n## {} at γ = {:.4}\n", run.dir.display(), run.gamma[k]);
    let names = ["ν", "b", "w", "δ", "a_b", "θ_b"];
    for (est, per_run) in estimators().iter().zip(&all) {
        let fit = &per_run[0][k];
        let p = fit.params;
        println!(
            "### {est}\n\nν = {:.3} ± {:.3}, b = {:.3} ± {:.3}, w = {:.3} ± {:.3}, δ = {:.3} ± {:.3}, a_b = {:.3} ± {:.3} (σ_H {:.3}), θ_b = {:.1}°; NLL = {:.1}, KS p = {:.3}\n",
            p.nu,
            fit.errors.nu,
            p.b,
            fit.errors.b,
            p.w,
            fit.errors.w,
            p.delta,
            fit.errors.delta,
            p.a_b,
            fit.errors.a_b,
            fit.hessian_errors.a_b,
            p.theta_b.to_degrees(),
            fit.neg_log_likelihood,
            fit.goodness.ks_p_value
        );
        println!("Correlation matrix:\n");
        println!("| | {} |", names.join(" | "));
        println!("|---|{}", "---|".repeat(6));
        for (i, row) in fit.correlation().iter().enumerate() {
            let cells: Vec<String> = row
                .iter()
                .map(|v| {
                    if v.is_finite() {
                        format!("{v:+.2}")
                    } else {
                        "—".into()
                    }
                })
                .collect();
            println!("| {} | {} |", names[i], cells.join(" | "));
        }
        if *est != JointEstimator::BinnedLeastSquares {
            let grid: Vec<f64> = (0..=16).map(|i| 0.05 * i as f64).collect();
            match profile_a_b(&run.inputs[k].sample(), fit, &grid, &opt) {
                Ok(prof) => {
                    println!("\nProfile likelihood ΔNLL(a_b):\n");
                    println!(
                        "| a_b | {} |",
                        prof.iter()
                            .map(|q| format!("{:.2}", q.a_b))
                            .collect::<Vec<_>>()
                            .join(" | ")
                    );
                    println!("|---|{}", "---|".repeat(prof.len()));
                    println!(
                        "| ΔNLL | {} |",
                        prof.iter()
                            .map(|q| format!("{:.1}", q.delta_nll))
                            .collect::<Vec<_>>()
                            .join(" | ")
                    );
                }
                Err(e) => println!("\nprofile: {e}"),
            }
        }
        println!();
    }
    println!("## a_b(γ) of {}\n", run.dir.display());
    let header: Vec<String> = estimators().iter().map(|e| e.to_string()).collect();
    println!("| γ | {} |", header.join(" | "));
    println!("|---|{}", "---|".repeat(header.len()));
    for k in 0..run.gamma.len() {
        let cells: Vec<String> = all
            .iter()
            .map(|per_run| {
                let f = &per_run[0][k];
                format!("{:.3} ± {:.3}", f.params.a_b, f.errors.a_b)
            })
            .collect();
        println!("| {:.4} | {} |", run.gamma[k], cells.join(" | "));
    }
    Ok(())
}
