//! Synthetic joint samples with known a_b: the joint fit recovers the
//! parameters, its α-integration matches a direct histogram of the samples,
//! and the per-bin fits + Fourier fit of b(α) see the same anisotropy.

use forcestat::fit_joint::{JointFitOptions, fit_joint_slices};
use forcestat::histogram::{Binning, histogram};
use forcestat::joint::JointParams;
use forcestat::synthetic::sample_joint;
use rand::SeedableRng;

fn truth() -> JointParams {
    JointParams {
        nu: 0.3,
        b: 0.8,
        w: 0.35,
        delta: 1.8,
        a_b: 0.45,
        theta_b: 1.2,
    }
}

/// Tolerance: 4 reported standard errors for every parameter (n = 40 000,
/// one paper-size state), plus an absolute 0.03 on a_b. The model is first
/// rescaled so its mean is exactly 1, as the constraint demands.
#[test]
fn joint_fit_recovers_a_b_and_integration_matches_histogram() {
    let mut t = truth();
    let m = t.mean();
    t.b /= m;
    t.w /= m;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
    let (f, a) = sample_joint(&t, 40_000, &mut rng).unwrap();
    let fit = fit_joint_slices(
        &f,
        &a,
        &JointFitOptions {
            target_mean: Some(1.0),
            ..Default::default()
        },
    )
    .unwrap();
    let (p, e) = (fit.params, fit.errors);
    assert!(fit.converged, "{fit:?}");
    assert!((p.mean() - 1.0).abs() < 1e-8, "moment constraint");
    assert!(
        (p.a_b - t.a_b).abs() < 4.0 * e.a_b && (p.a_b - t.a_b).abs() < 0.03,
        "{p:?} ± {e:?}"
    );
    let dth = (p.theta_b - t.theta_b).abs();
    assert!(dth < 4.0 * e.theta_b, "{p:?} ± {e:?}");
    assert!((p.nu - t.nu).abs() < 4.0 * e.nu, "{p:?} ± {e:?}");
    assert!((p.b - t.b).abs() < 4.0 * e.b, "{p:?} ± {e:?}");
    assert!((p.w - t.w).abs() < 4.0 * e.w, "{p:?} ± {e:?}");
    assert!((p.delta - t.delta).abs() < 4.0 * e.delta, "{p:?} ± {e:?}");
    assert!(fit.goodness.ks_p_value > 1e-3, "{:?}", fit.goodness);

    // Integration over α vs a direct histogram: the bin-averaged prediction
    // must agree within the multinomial errors (χ²/dof < 2 over 30 bins).
    let h = histogram(
        &f,
        &Binning::Linear {
            min: 0.0,
            max: 3.0,
            bins: 30,
        },
    )
    .unwrap();
    let gl = forcestat::quadrature::GaussLegendre::new(8).unwrap();
    let mut chi2 = 0.0;
    let mut dof = 0;
    for k in 0..30 {
        let (lo, hi) = (h.edges[k], h.edges[k + 1]);
        let pred = gl.integrate(lo, hi, |x| p.marginal_f(x, fit.norm)) / (hi - lo);
        if h.counts[k] >= 20 {
            chi2 += ((h.density[k] - pred) / h.sigma[k]).powi(2);
            dof += 1;
        }
    }
    assert!(chi2 / (dof as f64) < 2.0, "χ²/dof = {}", chi2 / dof as f64);
    // Implied anisotropies of the fit agree with those of the truth.
    let it = t.implied_anisotropies().unwrap();
    assert!((fit.implied.normal.amplitude - it.normal.amplitude).abs() < 0.03);
    assert!((fit.implied.fabric.amplitude - it.fabric.amplitude).abs() < 0.03);
}
