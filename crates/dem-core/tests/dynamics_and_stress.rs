//! Energy conservation of undamped frictionless dynamics, and the stress
//! tensor of hand-built configurations.

mod common;

use dem_box::Cell;
use dem_core::{ContactParams, Dashpots, DynamicsParams, Particles, System, Vector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn undamped_frictionless_dynamics_conserves_energy() {
    let params = ContactParams {
        mu: 0.0,
        gamma_n: 0.0,
        gamma_t: 0.0,
        ..ContactParams::default()
    };
    let cell = common::square_for(400, 0.86);
    let mut sys = common::random_system(cell, 400, 5, params);
    // Random velocities, then start from overlapping random positions.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for v in sys.particles_mut().velocities_mut() {
        *v = Vector::new(rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05));
    }
    // Soften the initial overlaps with a short damped run, then go undamped.
    sys.compute_forces(Dashpots::Off).unwrap();
    let damp = DynamicsParams {
        dt: 0.05,
        drag: 0.5,
        dashpots: Dashpots::Off,
    };
    sys.run_dynamics(&damp, 400).unwrap();
    for v in sys.particles_mut().velocities_mut() {
        *v = Vector::new(rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05));
    }
    sys.compute_forces(Dashpots::Off).unwrap();
    let energy = |s: &System| s.particles().kinetic_energy() + s.elastic_energy();
    let e0 = energy(&sys);
    let dt = 0.02;
    let run = DynamicsParams {
        dt,
        drag: 0.0,
        dashpots: Dashpots::Off,
    };
    let mut max_dev: f64 = 0.0;
    for _ in 0..100 {
        sys.run_dynamics(&run, 50).unwrap();
        max_dev = max_dev.max((energy(&sys) - e0).abs() / e0);
    }
    // Velocity Verlet: bounded O(Δt² ω²) fluctuation, ω² ~ 2z k_n/m_min ≈ 4;
    // with Δt = 0.02 the bound is 1e-3 of the total energy over 5000 steps.
    assert!(max_dev < 1e-3, "relative energy deviation {max_dev}");
    assert!(sys.neighbors().builds() > 1);
}

#[test]
fn stress_of_hand_built_configuration() {
    // One frictional contact at angle α with a loaded spring, plus a
    // separated disk. σ = (1/A) F ⊗ l with F = f_n n + f_t t.
    let alpha: f64 = 0.4;
    let d = 1.7;
    let n = Vector::new(alpha.cos(), alpha.sin());
    let c = Vector::new(10.0, 10.0);
    let p = Particles::new(
        vec![c + d * n, c, Vector::new(2.0, 2.0)],
        vec![1.0, 0.8, 1.0],
    )
    .unwrap();
    let params = ContactParams::default().without_damping();
    let mut s = System::new(Cell::rectangular(20.0, 16.0).unwrap(), p, params, 0.3).unwrap();
    s.compute_forces(Dashpots::Off).unwrap();
    // Rotate disk 1 by −0.02: the contact point of 1 moves, loading ξ = ρ₁·0.02.
    s.particles_mut().angles_mut()[1] = -0.02;
    s.compute_forces(Dashpots::Off).unwrap();
    let delta = 1.8 - d;
    let rho1 = 0.8 - delta / 2.0;
    let xi = rho1 * 0.02;
    let (fn_, ft) = (delta, -0.5 * xi);
    assert!(ft.abs() < 0.5 * fn_);
    let t = Vector::new(-n.y, n.x);
    let f = fn_ * n + ft * t;
    let l = d * n;
    let area = 320.0;
    let expected = [
        [f.x * l.x / area, f.x * l.y / area],
        [f.y * l.x / area, f.y * l.y / area],
    ];
    let st = s.stress();
    for a in 0..2 {
        for b in 0..2 {
            assert!(
                (st.tensor[a][b] - expected[a][b]).abs() < 1e-15,
                "σ[{a}][{b}]"
            );
        }
    }
    let p = 0.5 * (expected[0][0] + expected[1][1]);
    assert!((st.pressure - p).abs() < 1e-15);
    // Not in torque balance, so σ has the antisymmetric part f_t d/(2A) … with sign.
    assert!((st.antisymmetric - 0.5 * (expected[0][1] - expected[1][0])).abs() < 1e-16);
    assert!((st.antisymmetric.abs() - ft.abs() * d / (2.0 * area)).abs() < 1e-16);
    let z = s.coordination(1);
    assert_eq!((z.contacts, z.rattlers), (1, 1));
    assert!((z.z - 2.0 / 3.0).abs() < 1e-15 && (z.z_without_rattlers - 1.0).abs() < 1e-15);
}

#[test]
fn isotropic_pair_lattice_has_no_shear_stress() {
    // Square lattice of equal disks compressed equally along x and y.
    let (m, a, r) = (6, 1.95, 1.0);
    let mut pos = Vec::new();
    for i in 0..m {
        for j in 0..m {
            pos.push(Vector::new((i as f64 + 0.5) * a, (j as f64 + 0.5) * a));
        }
    }
    let p = Particles::new(pos, vec![r; m * m]).unwrap();
    let mut s = System::new(
        Cell::square(m as f64 * a).unwrap(),
        p,
        ContactParams::default(),
        0.3,
    )
    .unwrap();
    s.compute_forces(Dashpots::Off).unwrap();
    let st = s.stress();
    // Each disk: two contacts (x and y) of force 0.05 and branch 1.95 ⇒ σ_xx = N·0.05·1.95/A.
    let expected = (m * m) as f64 * 0.05 * a / s.cell().area();
    assert!(
        (st.tensor[0][0] - expected).abs() < 1e-14 && (st.tensor[1][1] - expected).abs() < 1e-14
    );
    assert!(st.shear < 1e-15);
    assert_eq!(s.coordination(2).z, 4.0);
}
