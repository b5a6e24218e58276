//! Newton's third law, angular-momentum balance and thread-count determinism.

mod common;

use dem_box::Cell;
use dem_core::{ContactParams, Dashpots, DynamicsParams, System, Vector};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn loaded_system(seed: u64, n: usize, tilt: f64) -> System {
    let base = common::square_for(n, 0.9);
    let cell = Cell::new(base.lx(), base.ly(), tilt * base.lx()).unwrap();
    let mut sys = common::random_system(cell, n, seed, ContactParams::default());
    // Random motion builds up springs, some of them sliding.
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..10 {
        sys.compute_forces(Dashpots::Off).unwrap();
        common::jiggle(&mut sys, 0.03, &mut rng);
    }
    let p = sys.particles_mut().view_mut();
    for i in 0..p.vel.len() {
        p.vel[i] = Vector::new((i % 7) as f64 * 0.01 - 0.03, (i % 5) as f64 * 0.01 - 0.02);
        p.omega[i] = (i % 3) as f64 * 0.02 - 0.02;
    }
    sys.compute_forces(Dashpots::On).unwrap();
    sys
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn newton_and_angular_momentum(seed in 0u64..1000, tilt in -0.5f64..0.5) {
        let sys = loaded_system(seed, 300, tilt);
        let p = sys.particles();
        let total: Vector = p.forces().iter().copied().sum();
        let scale: f64 = p.forces().iter().map(|f| f.length()).sum::<f64>().max(1e-300);
        prop_assert!(total.length() <= 1e-14 * scale, "ΣF = {total:?}");
        // Σ_c l × F_c + Σ_i T_i = 0: the torque of every pair about any point vanishes.
        // (Uses the pair forces with dashpots: recompute them from the net forces' pairs.)
        let mut moment = 0.0;
        let mut mscale = 0.0;
        for t in p.torques() {
            moment += t;
            mscale += t.abs();
        }
        for c in pair_forces(&sys) {
            moment += c.0.perp_dot(c.1);
            mscale += c.0.perp_dot(c.1).abs();
        }
        prop_assert!(moment.abs() <= 1e-13 * mscale.max(1e-300), "ΣM = {moment}");
        let cs = sys.contacts();
        prop_assert!(cs.iter().any(|c| c.sliding) && cs.iter().any(|c| !c.sliding));
        for c in &cs {
            prop_assert!(c.ft.abs() <= 0.5 * c.fn_ * (1.0 + 1e-12));
        }
    }
}

/// (branch, force on i) of every contact, with dashpots, recomputed
/// independently of the force loop from positions, velocities and ξ.
fn pair_forces(sys: &System) -> Vec<(Vector, Vector)> {
    common::recomputed_contacts(sys)
        .iter()
        .map(|c| (c.branch, c.force.vector(&c.geometry)))
        .collect()
}

fn run_with_threads(threads: usize) -> (Vec<Vector>, Vec<f64>, Vec<f64>) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut sys = loaded_system(7, 3000, 0.2);
        let dp = DynamicsParams {
            dt: 0.05,
            drag: 0.1,
            dashpots: Dashpots::On,
        };
        sys.run_dynamics(&dp, 200).unwrap();
        let p = sys.particles();
        let xi = sys.neighbors().pairs().map(|s| s.xi).collect();
        (p.forces().to_vec(), p.torques().to_vec(), xi)
    })
}

#[test]
fn one_and_two_threads_are_bit_identical() {
    let a = run_with_threads(1);
    let b = run_with_threads(2);
    let bits = |v: &[Vector]| {
        v.iter()
            .flat_map(|x| [x.x.to_bits(), x.y.to_bits()])
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a.0), bits(&b.0));
    assert_eq!(
        a.1.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        b.1.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
    assert_eq!(
        a.2.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        b.2.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
}
