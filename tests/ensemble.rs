//! Ensemble pooling of independent runs.

use softshear::ensemble::{MeanError, pool};
use softshear::{AnalysisOptions, RunConfig, Silent, analyse_run, run};
use test_support::scratch;

fn tiny(seed: u64, gamma_max: f64) -> softshear::RunAnalysis {
    let mut c = RunConfig::default();
    c.packing.n = 300;
    c.packing.seed = seed;
    c.shear.gamma_max = gamma_max;
    c.shear.dgamma = 1e-3;
    let dir = scratch(&format!("{seed}-{gamma_max}"));
    run(&c, &dir, &mut Silent).unwrap();
    let a = analyse_run(&dir, &AnalysisOptions::default()).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    a
}

#[test]
fn pooling_gives_mean_and_standard_error_per_state() {
    let runs = [tiny(1, 0.004), tiny(2, 0.004)];
    let e = pool(&runs).unwrap();
    assert_eq!(e.seeds, 2);
    assert_eq!(e.states.len(), runs[0].states.len());
    for (k, s) in e.states.iter().enumerate() {
        let (x, y) = (
            runs[0].states[k].stress_ratio,
            runs[1].states[k].stress_ratio,
        );
        assert!((s.stress_ratio.mean - 0.5 * (x + y)).abs() < 1e-15);
        // Two samples: standard error = |x − y|/2.
        assert!((s.stress_ratio.error - 0.5 * (x - y).abs()).abs() < 1e-15);
        let pm: f64 = s
            .p_fn
            .iter()
            .zip(&runs[0].states[k].p_fn.edges.windows(2).collect::<Vec<_>>())
            .map(|(m, w)| m.mean * (w[1] - w[0]))
            .sum();
        assert!(
            pm > 0.9 && pm <= 1.0 + 1e-12,
            "pooled P(f_n) integrates to {pm}"
        );
    }
}

#[test]
fn runs_on_different_grids_are_refused() {
    let runs = [tiny(3, 0.002), tiny(3, 0.003)];
    assert!(pool(&runs).is_err());
    assert!(pool(&[]).is_err());
    let m = MeanError::of(&[2.0]);
    assert_eq!(m.mean, 2.0);
    assert!(m.error.is_nan());
}
