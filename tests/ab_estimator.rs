//! The a_b estimator of the analysis on a small real run (2 000 disks,
//! 21 states to γ = 0.02): the default estimator's a_b(γ) scatters from
//! state to state no more than its error bars allow (r ≤ 1.5, the goal of
//! docs/ab-estimators.md), the free MLE is kept beside it and equals a
//! direct fit, the shared-shape estimator shares ν and δ, and the analysis
//! gives the same bits on one thread and on two.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use softshear::forcestat::fit_joint::{JointEstimator, fit_joint_sample};
use softshear::store::RunDir;
use softshear::{
    AnalysisOptions, RunAnalysis, RunConfig, STEP_SCATTER_GAMMA, Silent, StateContacts,
    analyse_run, run,
};
use test_support::scratch;

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

fn stored_run() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = scratch("stored-run");
        let mut c = RunConfig::default();
        c.packing.n = 2000;
        c.packing.seed = 3;
        c.shear.gamma_max = 0.02;
        c.shear.dgamma = 1e-3;
        assert_eq!(pool(2).install(|| run(&c, &d, &mut Silent)).unwrap(), 21);
        d
    })
}

/// Bit identity of two analyses: their JSON (NaN, which is not equal to
/// itself, is null in both) and every float's bits are the text's.
fn assert_same(a: &RunAnalysis, b: &RunAnalysis) {
    let (x, y) = (
        serde_json::to_string(a).unwrap(),
        serde_json::to_string(b).unwrap(),
    );
    if let Some(i) = x.bytes().zip(y.bytes()).position(|(p, q)| p != q) {
        let from = i.saturating_sub(200);
        panic!(
            "differ at byte {i}: …{} vs …{}",
            &x[from..(i + 50).min(x.len())],
            &y[from..(i + 50).min(y.len())]
        );
    }
    assert_eq!(x.len(), y.len());
}

fn analysis(estimator: JointEstimator, threads: usize) -> RunAnalysis {
    let opt = AnalysisOptions {
        ab_estimator: estimator,
        ..Default::default()
    };
    pool(threads).install(|| analyse_run(stored_run(), &opt).unwrap())
}

/// r by hand: the rms step of a_b over the jammed states with γ ≥ 0.01,
/// over √2 times the rms error.
fn ratio(a: &RunAnalysis, mle: bool) -> f64 {
    let (v, e): (Vec<f64>, Vec<f64>) = a
        .states
        .iter()
        .filter(|s| s.jammed && s.gamma >= STEP_SCATTER_GAMMA - 1e-12)
        .map(|s| {
            let j = if mle {
                s.joint_mle.as_ref()
            } else {
                s.joint.as_ref()
            };
            let j = j.unwrap();
            (j.params.a_b, j.errors.a_b)
        })
        .unzip();
    assert!(v.len() >= 10, "{} saturated states", v.len());
    let steps: f64 =
        v.windows(2).map(|w| (w[1] - w[0]).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
    let errors: f64 = e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64;
    (steps / (2.0 * errors)).sqrt()
}

#[test]
fn the_default_estimator_scatters_within_its_errors() {
    let a = analysis(AnalysisOptions::default().ab_estimator, 2);
    assert_eq!(a.estimator, JointEstimator::BinnedLeastSquares);
    let r = ratio(&a, false);
    assert!(r <= 1.5, "r = {r}");
    let reported = a.a_b_step_scatter.unwrap();
    assert!(
        (reported.ratio - r).abs() < 1e-12 * r,
        "{reported:?} vs {r}"
    );
    assert!((a.a_b_step_scatter_mle.unwrap().ratio - ratio(&a, true)).abs() < 1e-9);
    let summary = softshear::tables::summary(&a);
    assert_eq!(summary.a_b_step_scatter_ratio, reported.ratio);
    assert!(a.ab_mle_fit.is_some() || a.fit_failures.iter().any(|f| f.contains("free MLE")));
    // Every state's fit says what made it; the free MLE kept beside it is
    // the fit of the same contacts made directly.
    let store = RunDir::new(stored_run());
    for (k, s) in a.states.iter().enumerate() {
        let j = s.joint.as_ref().unwrap();
        assert_eq!(j.estimator, JointEstimator::BinnedLeastSquares);
        let snap = store.load_state(k).unwrap();
        let input = StateContacts::of_snapshot(&snap)
            .unwrap()
            .joint_input(a.options.error_blocks)
            .unwrap();
        let direct = fit_joint_sample(
            &input.sample(),
            JointEstimator::Mle,
            &a.options.joint_fit_options(),
        )
        .unwrap();
        assert_eq!(s.joint_mle.as_ref(), Some(&direct), "state {k}");
    }
}

#[test]
fn the_shared_shape_estimator_shares_nu_and_delta_on_any_thread_count() {
    let a = analysis(JointEstimator::SharedShape, 2);
    assert_same(&a, &analysis(JointEstimator::SharedShape, 1));
    let jammed: Vec<_> = a.states.iter().take_while(|s| s.jammed).collect();
    assert!(jammed.len() > 10);
    let first = jammed[0].joint.as_ref().unwrap().params;
    for s in &jammed {
        let j = s.joint.as_ref().unwrap();
        assert_eq!(j.estimator, JointEstimator::SharedShape);
        assert_eq!((j.params.nu, j.params.delta), (first.nu, first.delta));
        assert!(s.joint_mle.is_some());
    }
    assert!(ratio(&a, false) <= 1.5, "r = {}", ratio(&a, false));
}

#[test]
fn the_binned_estimator_gives_the_same_bits_on_one_thread_and_two() {
    assert_same(
        &analysis(JointEstimator::BinnedLeastSquares, 1),
        &analysis(JointEstimator::BinnedLeastSquares, 2),
    );
}
