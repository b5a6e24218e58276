//! Seeded samples from known stretched exponentials: the per-bin MLE
//! recovers (ν, b, w, δ), its reported errors are honest, and the error
//! shrinks like 1/√n.

use forcestat::fit_bin::{BinFitOptions, fit_stretched_exp};
use forcestat::stretched_exp::StretchedExp;
use forcestat::synthetic::sample_stretched_exp;
use rand::SeedableRng;

fn fit(truth: &StretchedExp, n: usize, seed: u64) -> forcestat::fit_bin::StretchedExpFit {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let f = sample_stretched_exp(truth, n, &mut rng);
    fit_stretched_exp(&f, &BinFitOptions::default()).unwrap()
}

/// Tolerance: 4 reported standard errors (a fit outside has probability
/// ~6e-5 per parameter if the errors are right), at n = 2500 (one paper
/// bin), 10 000 and 40 000; and within 4 σ_asym(n) = 4 σ(40 000)·√(40 000/n),
/// a tolerance that shrinks like 1/√n. (The errors reported at n = 2500 are
/// not yet asymptotic for the strongly correlated (ν, b, w, δ): their ratio
/// to the n = 40 000 errors is 4–7 rather than 4, so the test does not
/// require that ratio.)
#[test]
fn per_bin_fit_recovers_parameters_within_shrinking_tolerance() {
    for (k, truth) in [
        StretchedExp::new(0.3, 0.8, 0.35, 1.8).unwrap(),
        StretchedExp::new(0.5, 1.0, 0.3, 2.0).unwrap(),
        StretchedExp::new(0.1, 0.6, 0.45, 1.4).unwrap(),
    ]
    .iter()
    .enumerate()
    {
        let paper_size = fit(truth, 2500, 30 + k as u64);
        let small = fit(truth, 10_000, 10 + k as u64);
        let large = fit(truth, 40_000, 20 + k as u64);
        for r in [&paper_size, &small, &large] {
            assert!(r.converged, "{r:?}");
            let p = r.params;
            let e = r.errors;
            assert!((p.nu - truth.nu).abs() < 4.0 * e.nu, "nu {p:?} ± {e:?}");
            assert!((p.b - truth.b).abs() < 4.0 * e.b, "b {p:?} ± {e:?}");
            assert!((p.w - truth.w).abs() < 4.0 * e.w, "w {p:?} ± {e:?}");
            assert!(
                (p.delta - truth.delta).abs() < 4.0 * e.delta,
                "delta {p:?} ± {e:?}"
            );
            assert!(r.goodness.ks_p_value > 1e-3, "{:?}", r.goodness);
        }
        // Tolerance shrinking like 1/√n: 4 σ_asym(n) = 4 σ(40 000) √(40 000/n).
        for r in [&paper_size, &small] {
            let scale = (40_000.0 / r.n as f64).sqrt();
            let e = large.errors;
            let p = r.params;
            assert!((p.nu - truth.nu).abs() < 4.0 * e.nu * scale, "{p:?}");
            assert!((p.b - truth.b).abs() < 4.0 * e.b * scale, "{p:?}");
            assert!((p.w - truth.w).abs() < 4.0 * e.w * scale, "{p:?}");
            assert!(
                (p.delta - truth.delta).abs() < 4.0 * e.delta * scale,
                "{p:?}"
            );
        }
        // Absolute tolerances at n = 40000 for the paper-like parameters.
        assert!((large.params.b - truth.b).abs() < 0.05);
        assert!((large.params.delta - truth.delta).abs() < 0.15);
    }
}

/// For δ = 2 the family is exponential with statistics (ln f, f, f²), so
/// the MLE reproduces the sample mean exactly (docs/physics.md §6.3).
#[test]
fn delta_two_mle_reproduces_sample_mean() {
    let truth = StretchedExp::new(0.5, 1.0, 0.3, 2.0).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(77);
    let f = sample_stretched_exp(&truth, 5000, &mut rng);
    // Fit with δ near 2 from a start at the truth; check the mean identity
    // holds to the degree δ̂ = 2.
    let r = fit_stretched_exp(&f, &BinFitOptions::default()).unwrap();
    let tol = 0.02 * (r.params.delta - 2.0).abs() + 1e-6;
    assert!(
        (r.model_mean - r.sample_mean).abs() < tol.max(2e-3),
        "{r:?}"
    );
}

/// The reported errors are honest: over 30 seeded repetitions the scatter
/// of b̂ matches the mean reported σ(b) within 30% (the sd of an sd from
/// 30 reps is ~13%).
#[test]
fn reported_errors_match_repetition_scatter() {
    let truth = StretchedExp::new(0.3, 0.8, 0.35, 1.8).unwrap();
    let fits: Vec<_> = (0..30).map(|s| fit(&truth, 2000, 1000 + s)).collect();
    let bs: Vec<f64> = fits.iter().map(|r| r.params.b).collect();
    let m = bs.iter().sum::<f64>() / 30.0;
    let sd = (bs.iter().map(|b| (b - m).powi(2)).sum::<f64>() / 29.0).sqrt();
    let reported = fits.iter().map(|r| r.errors.b).sum::<f64>() / 30.0;
    assert!(
        (sd / reported - 1.0).abs() < 0.3,
        "scatter {sd} vs reported {reported}"
    );
}
