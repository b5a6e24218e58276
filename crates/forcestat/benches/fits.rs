//! Criterion bench: one paper-size state (40 000 contacts from the joint
//! model), the 12 per-bin fits, the b(α) Fourier fit and the joint fit.

use criterion::{Criterion, criterion_group, criterion_main};
use forcestat::fit_bin::{AngularFitOptions, fit_angular_bins_slices};
use forcestat::fit_joint::{JointFitOptions, fit_joint_slices};
use forcestat::fourier_fit::{BinParameter, fit_bin_parameter};
use forcestat::joint::JointParams;
use forcestat::synthetic::sample_joint;
use rand::SeedableRng;
use std::hint::black_box;

fn state() -> (Vec<f64>, Vec<f64>) {
    let mut p = JointParams {
        nu: 0.3,
        b: 0.8,
        w: 0.35,
        delta: 1.8,
        a_b: 0.45,
        theta_b: std::f64::consts::FRAC_PI_2,
    };
    let m = p.mean();
    p.b /= m;
    p.w /= m;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2024);
    sample_joint(&p, 40_000, &mut rng).expect("valid parameters")
}

fn bench_fits(c: &mut Criterion) {
    let (f, a) = state();
    c.bench_function("12 bins + b(α) + joint fit, 40k contacts", |bch| {
        bch.iter(|| {
            let bins =
                fit_angular_bins_slices(&f, &a, &AngularFitOptions::default()).expect("bins");
            let b = fit_bin_parameter(&bins, BinParameter::B).expect("b fit");
            let joint = fit_joint_slices(&f, &a, &JointFitOptions::default()).expect("joint");
            black_box((b, joint))
        })
    });
    c.bench_function("12 per-bin fits, 40k contacts", |bch| {
        bch.iter(|| {
            black_box(fit_angular_bins_slices(
                &f,
                &a,
                &AngularFitOptions::default(),
            ))
        })
    });
    c.bench_function("joint fit, 40k contacts", |bch| {
        bch.iter(|| black_box(fit_joint_slices(&f, &a, &JointFitOptions::default())))
    });
}

// criterion's macros generate undocumented items.
#[allow(missing_docs)]
mod group {
    use super::*;
    criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench_fits
    }
}
criterion_main!(group::benches);
