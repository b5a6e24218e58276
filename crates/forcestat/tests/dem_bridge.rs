//! `ContactSet::from_records` against dem-core's own forces: a packing with
//! loaded tangential springs, whose per-disk forces (computed by dem-core's
//! kernel, not from the contact records) must equal the sum over the set's
//! contacts of F = F_n n + f_t t with forcestat's conventions. A wrong sign
//! of f_t, a flipped branch vector or an α that is not the normal's
//! direction fails it. And dem-core's stress invariants converted to
//! forcestat's, against forcestat's own and against the eigenproblem.

use dem_box::Cell;
use dem_core::observables::Stress;
use dem_core::{ContactParams, Dashpots, Particles, System, Vector};
use forcestat::anisotropy::{StressInvariants, stress_invariants};
use forcestat::sample::ContactSet;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// 64 disks on a square lattice of spacing 1.9 (radii 0.95–1.05, so most
/// neighbours overlap), then every disk moved and turned a little so that
/// the springs load.
fn loaded_system() -> System {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (side, a) = (8, 1.9);
    let mut pos = Vec::new();
    let mut radii = Vec::new();
    for i in 0..side {
        for j in 0..side {
            pos.push(Vector::new(a * (i as f64 + 0.5), a * (j as f64 + 0.5)));
            radii.push(rng.random_range(0.95..1.05));
        }
    }
    let p = Particles::new(pos, radii).unwrap();
    let cell = Cell::square(a * side as f64).unwrap();
    let mut sys = System::new(cell, p, ContactParams::default(), 0.3).unwrap();
    sys.compute_forces(Dashpots::Off).unwrap();
    for _ in 0..3 {
        for k in 0..side * side {
            let d = Vector::new(rng.random_range(-0.01..0.01), rng.random_range(-0.01..0.01));
            sys.particles_mut().positions_mut()[k] += d;
            sys.particles_mut().angles_mut()[k] += rng.random_range(-0.02..0.02);
        }
        sys.compute_forces(Dashpots::Off).unwrap();
    }
    sys
}

#[test]
fn the_set_of_a_state_gives_back_the_kernels_forces_on_every_disk() {
    let sys = loaded_system();
    let records = sys.contacts();
    let set = ContactSet::from_records(&records).unwrap();
    assert_eq!(set.len(), records.len());
    assert!(set.len() > 60, "{} contacts", set.len());
    let loaded = set.f_t().iter().filter(|f| f.abs() > 1e-4).count();
    assert!(
        loaded > set.len() / 2,
        "{loaded} of {} springs loaded",
        set.len()
    );

    let branch = set.branch().unwrap();
    let n = sys.particles().len();
    let mut force = vec![Vector::ZERO; n];
    for (k, r) in records.iter().enumerate() {
        let l = Vector::from_array(branch[k]);
        let normal = l / l.length();
        // α is the normal's direction up to π.
        let (s, c) = set.alpha()[k].sin_cos();
        assert!(
            (normal.perp_dot(Vector::new(c, s))).abs() < 1e-12,
            "contact {k}"
        );
        let tangent = normal.perp();
        let f = set.f_n()[k] * normal + set.f_t()[k] * tangent;
        force[r.i as usize] += f;
        force[r.j as usize] -= f;
    }
    let scale = set.mean_f_n();
    for (i, (mine, kernel)) in force.iter().zip(sys.particles().forces()).enumerate() {
        assert!(
            (*mine - *kernel).length() < 1e-10 * scale,
            "disk {i}: {mine} from the set, {kernel} from the kernel"
        );
    }
}

#[test]
fn records_that_are_not_a_sample_are_errors() {
    let sys = loaded_system();
    let mut records = sys.contacts();
    records[3].fn_ = f64::NAN;
    assert!(ContactSet::from_records(&records).is_err());
    let mut records = sys.contacts();
    records[0].branch = Vector::ZERO;
    assert!(ContactSet::from_records(&records).is_err());
    assert!(ContactSet::from_records(&[]).unwrap().is_empty());
}

proptest! {
    /// A random tensor (its antisymmetric part ignored by both) with p > 0:
    /// the conversion gives forcestat's p, τ, σ₁, σ₂ and θ_σ, the angle
    /// dem-core's major axis in (−π/2, π/2] folded into [0, π); and
    /// (cos θ_σ, sin θ_σ) is the eigenvector of σ₂ of the symmetric part.
    #[test]
    fn the_stress_conversion_keeps_the_invariants_and_folds_the_axis(
        xx in -1.0f64..3.0,
        yy in -1.0f64..3.0,
        xy in -2.0f64..2.0,
        skew in -1e-3f64..1e-3,
    ) {
        prop_assume!(xx + yy > 1e-3);
        let sigma = [[xx, xy + skew], [xy - skew, yy]];
        let dem = Stress::from_tensor(sigma);
        let inv = StressInvariants::try_from(&dem).unwrap();
        let own = stress_invariants(sigma).unwrap();
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-14 * (1.0 + a.abs());
        prop_assert_eq!(inv.p, own.p);
        prop_assert!(close(inv.tau, own.tau) && close(inv.sigma_1, own.sigma_1));
        prop_assert!(close(inv.sigma_2, own.sigma_2) && close(inv.tau_over_p, own.tau_over_p));
        prop_assert_eq!(inv.theta_sigma, own.theta_sigma);
        // The documented ranges, and θ_σ = major_axis mod π.
        let pi = std::f64::consts::PI;
        prop_assert!(dem.major_axis > -pi / 2.0 && dem.major_axis <= pi / 2.0);
        prop_assert!((0.0..pi).contains(&inv.theta_sigma));
        let turns = (inv.theta_sigma - dem.major_axis) / pi;
        prop_assert!((turns - turns.round()).abs() < 1e-12 && turns.round().abs() <= 1.0);
        // σ n = σ₂ n for n along θ_σ, when the axis is defined (τ > 0).
        if inv.tau > 1e-6 {
            let (s, c) = inv.theta_sigma.sin_cos();
            let r0 = xx * c + xy * s - inv.sigma_2 * c;
            let r1 = xy * c + yy * s - inv.sigma_2 * s;
            prop_assert!(r0.hypot(r1) < 1e-12 * (1.0 + inv.sigma_2.abs()), "{r0:e} {r1:e}");
        }
    }
}

#[test]
fn a_stress_that_is_no_compression_does_not_convert() {
    let tensile = Stress::from_tensor([[-1.0, 0.2], [0.2, 0.5]]);
    assert!(StressInvariants::try_from(&tensile).is_err());
    let nan = Stress::from_tensor([[f64::NAN, 0.0], [0.0, 1.0]]);
    assert!(StressInvariants::try_from(&nan).is_err());
    // The state of a loaded packing converts to the invariants of its tensor.
    let s = loaded_system().stress();
    let inv = StressInvariants::try_from(&s).unwrap();
    assert_eq!(inv.p, stress_invariants(s.tensor).unwrap().p);
    assert!(inv.p > 0.0);
}
