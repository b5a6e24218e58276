//! The joint-fit estimators on synthetic samples with known parameters:
//! each recovers the truth; their errors are honest (the scatter of a_b
//! over independent replications matches the reported σ); the
//! cluster-robust errors count correlated contacts; the shared-shape fit
//! of a series recovers every state's a_b and the shared ν, δ and does not
//! depend on the thread count; the step scatter ratio is 1 for independent
//! noise with known errors.

use forcestat::fit_joint::{
    ErrorModel, JointEstimator, JointFit, JointFitOptions, JointSample, StepScatter,
    fit_joint_sample, fit_joint_series, profile_a_b,
};
use forcestat::joint::JointParams;
use forcestat::synthetic::sample_joint;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A saturated-state truth (δ = 2, so the fixed-δ estimator is unbiased),
/// rescaled to mean 1 as the constraint imposes.
fn truth(a_b: f64) -> JointParams {
    let mut t = JointParams {
        nu: 0.2,
        b: 0.8,
        w: 0.4,
        delta: 2.0,
        a_b,
        theta_b: 1.2,
    };
    let m = t.mean();
    t.b /= m;
    t.w /= m;
    t
}

fn options() -> JointFitOptions {
    JointFitOptions {
        target_mean: Some(1.0),
        ..Default::default()
    }
}

fn fit(f: &[f64], a: &[f64], est: JointEstimator) -> JointFit {
    let s = JointSample {
        f,
        alpha: a,
        clusters: None,
    };
    fit_joint_sample(&s, est, &options()).unwrap()
}

const PER_STATE: [JointEstimator; 3] = [
    JointEstimator::Mle,
    JointEstimator::FixedDelta { delta: 2.0 },
    JointEstimator::BinnedLeastSquares,
];

/// Tolerance: every parameter within 4 reported σ, a_b also within 0.03
/// (n = 20 000, about one 10 000-disk state).
#[test]
fn every_per_state_estimator_recovers_the_truth() {
    let t = truth(0.4);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (f, a) = sample_joint(&t, 20_000, &mut rng).unwrap();
    for est in PER_STATE {
        let j = fit(&f, &a, est);
        let (p, e) = (j.params, j.errors);
        assert_eq!(j.estimator, est);
        assert!(j.converged, "{est}: {}", j.termination);
        assert!((p.mean() - 1.0).abs() < 1e-8, "{est}: first moment");
        let near = |x: f64, y: f64, s: f64| (x - y).abs() <= 4.0 * s;
        assert!(
            near(p.a_b, t.a_b, e.a_b) && (p.a_b - t.a_b).abs() < 0.03,
            "{est}: a_b {} ± {} vs {}",
            p.a_b,
            e.a_b,
            t.a_b
        );
        assert!(near(p.theta_b, t.theta_b, e.theta_b), "{est}: θ_b");
        assert!(near(p.nu, t.nu, e.nu), "{est}: ν {} ± {}", p.nu, e.nu);
        assert!(near(p.b, t.b, e.b), "{est}: b {} ± {}", p.b, e.b);
        assert!(near(p.w, t.w, e.w), "{est}: w {} ± {}", p.w, e.w);
        if est == (JointEstimator::FixedDelta { delta: 2.0 }) {
            assert_eq!(p.delta, 2.0);
            assert_eq!(e.delta, 0.0);
        } else {
            assert!(
                near(p.delta, t.delta, e.delta),
                "{est}: δ {} ± {}",
                p.delta,
                e.delta
            );
        }
    }
}

/// Over 24 independent samples of 3 000 contacts, the standard deviation
/// of each estimator's a_b is its reported σ to within [0.7, 1.4] (the
/// ratio's own sampling error is about 15 %).
#[test]
fn the_reported_errors_match_the_scatter_over_replications() {
    let t = truth(0.3);
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let samples: Vec<_> = (0..24)
        .map(|_| sample_joint(&t, 3000, &mut rng).unwrap())
        .collect();
    for est in PER_STATE {
        let fits: Vec<JointFit> = samples.iter().map(|(f, a)| fit(f, a, est)).collect();
        let v: Vec<f64> = fits.iter().map(|j| j.params.a_b).collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt();
        let rms =
            (fits.iter().map(|j| j.errors.a_b.powi(2)).sum::<f64>() / fits.len() as f64).sqrt();
        let ratio = sd / rms;
        assert!(
            (0.7..1.4).contains(&ratio),
            "{est}: sd {sd} vs σ {rms} (ratio {ratio})"
        );
        // Unbiased to within the error of the mean (4σ/√24).
        assert!(
            (m - t.a_b).abs() < 4.0 * rms / (v.len() as f64).sqrt(),
            "{est}: mean {m}"
        );
    }
}

/// Every contact present four times with its copies in one cluster: the
/// estimate is unchanged, the Hessian error halves (it counts 4n contacts),
/// and the cluster-robust error stays that of the n distinct contacts.
#[test]
fn cluster_robust_errors_count_correlated_contacts_once() {
    let t = truth(0.35);
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let (f, a) = sample_joint(&t, 4000, &mut rng).unwrap();
    let single = fit(&f, &a, JointEstimator::Mle);
    let f4: Vec<f64> = f.iter().flat_map(|&x| [x; 4]).collect();
    let a4: Vec<f64> = a.iter().flat_map(|&x| [x; 4]).collect();
    let clusters: Vec<u32> = (0..f.len() as u32).flat_map(|i| [i; 4]).collect();
    let s = JointSample {
        f: &f4,
        alpha: &a4,
        clusters: Some(&clusters),
    };
    let four = fit_joint_sample(&s, JointEstimator::Mle, &options()).unwrap();
    assert!((four.params.a_b - single.params.a_b).abs() < 1e-4);
    let h = four.hessian_errors.a_b / single.hessian_errors.a_b;
    assert!((h - 0.5).abs() < 0.02, "Hessian ratio {h}");
    let r = four.errors.a_b / single.errors.a_b;
    assert!((r - 1.0).abs() < 0.05, "cluster-robust ratio {r}");
    // Without the clusters the sandwich is fooled like the Hessian.
    let unclustered = JointSample {
        clusters: None,
        ..s
    };
    let naive = fit_joint_sample(&unclustered, JointEstimator::Mle, &options()).unwrap();
    assert!((naive.errors.a_b / single.errors.a_b - 0.5).abs() < 0.05);
    // And the Hessian error model reports the Hessian errors.
    let o = JointFitOptions {
        errors: ErrorModel::Hessian,
        ..options()
    };
    let hess = fit_joint_sample(&s, JointEstimator::Mle, &o).unwrap();
    assert_eq!(hess.errors, hess.hessian_errors);
}

/// Three states with a_b = 0.1, 0.25, 0.4 and the same ν, δ: the shared fit
/// recovers each a_b and the shared ν and δ (4σ), and gives the same bits
/// on one thread and on two.
#[test]
fn the_shared_shape_fit_recovers_a_series_on_any_thread_count() {
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let truths: Vec<JointParams> = [0.1, 0.25, 0.4].map(truth).to_vec();
    let data: Vec<(Vec<f64>, Vec<f64>)> = truths
        .iter()
        .map(|t| sample_joint(t, 6000, &mut rng).unwrap())
        .collect();
    let samples: Vec<JointSample> = data
        .iter()
        .map(|(f, a)| JointSample {
            f,
            alpha: a,
            clusters: None,
        })
        .collect();
    let on = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                fit_joint_series(&samples, JointEstimator::SharedShape, &options()).unwrap()
            })
    };
    let fits = on(1);
    assert_eq!(fits, on(2));
    for (j, t) in fits.iter().zip(&truths) {
        assert_eq!(j.estimator, JointEstimator::SharedShape);
        assert!(j.converged, "{}", j.termination);
        assert_eq!(j.params.nu, fits[0].params.nu);
        assert_eq!(j.params.delta, fits[0].params.delta);
        assert!(
            (j.params.a_b - t.a_b).abs() < 4.0 * j.errors.a_b,
            "{:?} ± {:?}",
            j.params,
            j.errors
        );
        assert!(
            (j.params.nu - t.nu).abs() < 4.0 * j.errors.nu,
            "ν {:?}",
            j.errors
        );
        assert!((j.params.delta - t.delta).abs() < 4.0 * j.errors.delta);
        assert!((j.params.mean() - 1.0).abs() < 1e-8);
    }
    // Sharing ν and δ makes a_b better determined than in a free fit.
    let free = fit(&data[2].0, &data[2].1, JointEstimator::Mle);
    assert!(fits[2].hessian_errors.a_b < free.hessian_errors.a_b);
}

/// The profile likelihood is 0 at the fit and 1/2 one Hessian σ away (the
/// likelihood is quadratic there for a well-determined a_b), and it rises
/// on both sides.
#[test]
fn the_profile_likelihood_is_quadratic_near_the_fit() {
    let t = truth(0.3);
    let mut rng = ChaCha8Rng::seed_from_u64(51);
    let (f, a) = sample_joint(&t, 10_000, &mut rng).unwrap();
    let s = JointSample {
        f: &f,
        alpha: &a,
        clusters: None,
    };
    let j = fit_joint_sample(&s, JointEstimator::Mle, &options()).unwrap();
    let sg = j.hessian_errors.a_b;
    let grid = [
        j.params.a_b - 2.0 * sg,
        j.params.a_b - sg,
        j.params.a_b,
        j.params.a_b + sg,
        j.params.a_b + 2.0 * sg,
    ];
    let p = profile_a_b(&s, &j, &grid, &options()).unwrap();
    assert!(p[2].delta_nll.abs() < 1e-6, "{:?}", p[2]);
    for (k, want) in [(0, 2.0), (1, 0.5), (3, 0.5), (4, 2.0)] {
        assert!(
            (p[k].delta_nll - want).abs() < 0.2 * want,
            "{k}: {} vs {want}",
            p[k].delta_nll
        );
    }
    // A binned fit has no likelihood to profile.
    let b = fit_joint_sample(&s, JointEstimator::BinnedLeastSquares, &options()).unwrap();
    assert!(profile_a_b(&s, &b, &grid, &options()).is_err());
}

/// Independent Gaussian noise of known σ gives r = 1 (to its sampling
/// error, 1/√(2·steps) ≈ 0.02 here), and an error bar three times too
/// small gives r = 3.
#[test]
fn the_step_scatter_ratio_is_one_for_honest_independent_errors() {
    let mut rng = ChaCha8Rng::seed_from_u64(61);
    let sigma = 0.02;
    let v: Vec<f64> = (0..2000)
        .map(|_| {
            // Box–Muller.
            let (u1, u2): (f64, f64) = (rng.random(), rng.random());
            0.4 + sigma * (-2.0 * (1.0 - u1).ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        })
        .collect();
    let r = StepScatter::of(&v, &vec![sigma; v.len()]).unwrap();
    assert!((r.ratio - 1.0).abs() < 0.06, "{r:?}");
    let r3 = StepScatter::of(&v, &vec![sigma / 3.0; v.len()]).unwrap();
    assert!((r3.ratio / r.ratio - 3.0).abs() < 1e-12);
    assert!(StepScatter::of(&v[..1], &[sigma]).is_none());
    assert!(StepScatter::of(&v[..2], &[sigma, 0.0]).is_none());
}

#[test]
fn bad_inputs_are_errors_that_name_them() {
    let t = truth(0.2);
    let mut rng = ChaCha8Rng::seed_from_u64(71);
    let (f, a) = sample_joint(&t, 500, &mut rng).unwrap();
    let short = [0u32; 3];
    let s = JointSample {
        f: &f,
        alpha: &a,
        clusters: Some(&short),
    };
    let e = fit_joint_sample(&s, JointEstimator::Mle, &options()).unwrap_err();
    assert!(e.to_string().contains("clusters"), "{e}");
    let s = JointSample {
        clusters: None,
        ..s
    };
    let e =
        fit_joint_sample(&s, JointEstimator::FixedDelta { delta: 0.9 }, &options()).unwrap_err();
    assert!(e.to_string().contains("delta"), "{e}");
    let tiny = JointSample {
        f: &f[..50],
        alpha: &a[..50],
        clusters: None,
    };
    let e = fit_joint_series(&[s, tiny], JointEstimator::SharedShape, &options()).unwrap_err();
    assert!(e.to_string().contains("state 1"), "{e}");
}

/// An exponential sample (δ → 1, the edge of the model) of 10⁵ contacts,
/// where the likelihood's gradient cannot get below the precision of its
/// quadrature: the fits stop by L-BFGS at that floor instead of spending
/// hundreds of Nelder–Mead iterations on it (`softshear analyse` of 10⁶
/// contacts took 27 s with them).
#[test]
fn fits_at_the_edge_of_the_model_stop_at_the_gradient_floor() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let n = 100_000;
    let a: Vec<f64> = (0..n)
        .map(|_| rng.random::<f64>() * std::f64::consts::PI)
        .collect();
    let f: Vec<f64> = a
        .iter()
        .map(|&al| {
            let aniso = 1.0 + 0.3 * (2.0 * (al - std::f64::consts::FRAC_PI_4)).cos();
            -(1.0 - rng.random::<f64>()).ln() * aniso
        })
        .collect();
    let mean = f.iter().sum::<f64>() / n as f64;
    let f: Vec<f64> = f.iter().map(|v| v / mean).collect();
    for est in [JointEstimator::Mle, JointEstimator::BinnedLeastSquares] {
        let fit = fit(&f, &a, est);
        assert!(
            !fit.termination.contains("Nelder"),
            "{est}: {} after {} iterations",
            fit.termination,
            fit.iterations
        );
        if est == JointEstimator::Mle {
            // The premise: the likelihood's optimum is at the model's edge.
            assert!(fit.params.delta < 1.1, "δ = {}", fit.params.delta);
        }
        // The anisotropy of the sample is found all the same.
        assert!(fit.params.a_b > 0.2, "{est}: a_b = {}", fit.params.a_b);
    }
}
