//! Rolling resistance: two-disk analytic cases (the rolling spring and its
//! torque, stick → roll at μ_r f_n, no load under a rigid rotation, the
//! energy) and LAMMPS `pair granular hooke … rolling sds` on the LAMMPS
//! packing with prescribed rotations (`tests/data/lammps-rolling`), equal
//! to rounding.

mod common;

use common::{data, differences, read_dump};
use dem_box::Cell;
use dem_core::lammps::read_data_file;
use dem_core::{ContactParams, Dashpots, Particles, RollingResistance, System, Vector};

const L: f64 = 40.0;

/// The linear law with k_r/k_n = 1/4, μ_r = 0.1, no dashpots; frictionless
/// tangentially when `mu` = 0 (so that the torques are the rolling ones).
fn law(mu: f64) -> ContactParams {
    ContactParams {
        mu,
        rolling: Some(RollingResistance {
            kr_ratio: 0.25,
            mu_r: 0.1,
        }),
        ..ContactParams::default().without_damping()
    }
}

fn pair(r1: f64, r2: f64, d: f64, params: ContactParams) -> System {
    let c = Vector::splat(L / 2.0);
    let p = Particles::new(vec![c + Vector::new(d, 0.0), c], vec![r1, r2]).unwrap();
    System::new(Cell::square(L).unwrap(), p, params, 0.3).unwrap()
}

#[test]
fn a_relative_rotation_loads_the_rolling_spring_until_it_rolls_at_mu_r_fn() {
    let (r1, r2, delta) = (1.0, 0.8, 0.05);
    let mut s = pair(r1, r2, r1 + r2 - delta, law(0.0));
    s.compute_forces(Dashpots::Off).unwrap();
    let reduced = r1 * r2 / (r1 + r2);
    let fn_ = s.contacts()[0].fn_;
    // Turn disk 0 by small steps: ξ_r = R* θ, T_0 = −k_r R*² θ, T_1 = −T_0.
    let step = 1e-3;
    let theta_star = 0.1 * fn_ / (0.25 * reduced); // where k_r ξ_r = μ_r f_n
    let mut theta = 0.0;
    let mut rolled = false;
    for _ in 0..((2.0 * theta_star / step) as usize) {
        s.particles_mut().angles_mut()[0] += step;
        theta += step;
        s.compute_forces(Dashpots::Off).unwrap();
        let t = s.particles().torques();
        let c = s.contacts()[0];
        assert_eq!(t[0], -t[1], "the torques balance");
        assert_eq!(c.ft, 0.0);
        if theta < theta_star - step {
            assert!((c.xi_roll - reduced * theta).abs() < 1e-12, "θ = {theta}");
            assert!((t[0] + 0.25 * reduced * reduced * theta).abs() < 1e-13);
        } else if theta > theta_star + step {
            rolled = true;
            // At the cap: |f_r| = μ_r f_n, the spring reset to μ_r f_n/k_r.
            assert!((t[0] + reduced * 0.1 * fn_).abs() < 1e-15, "θ = {theta}");
            assert!((c.xi_roll - 0.1 * fn_ / 0.25).abs() < 1e-15);
            assert!((c.rolling_torque - t[0]).abs() < 1e-17);
        }
    }
    assert!(rolled);
    // Turning back unloads the spring elastically from the cap.
    s.particles_mut().angles_mut()[0] -= 0.2 * theta_star;
    s.compute_forces(Dashpots::Off).unwrap();
    let c = s.contacts()[0];
    let expected = 0.1 * fn_ / 0.25 - reduced * 0.2 * theta_star;
    assert!((c.xi_roll - expected).abs() < 1e-12);
}

#[test]
fn a_rigid_rotation_of_the_pair_leaves_the_rolling_spring_alone() {
    let mut s = pair(1.0, 0.9, 1.85, law(0.5));
    s.compute_forces(Dashpots::Off).unwrap();
    s.particles_mut().angles_mut()[1] -= 0.01;
    s.compute_forces(Dashpots::Off).unwrap();
    let xi_r0 = s.contacts()[0].xi_roll;
    assert!(xi_r0 > 0.0);
    let c = Vector::splat(L / 2.0);
    let r0 = s.particles().positions()[0] - c;
    let th0 = s.particles().angles().to_vec();
    for k in 1..=100 {
        let a = 0.9 * k as f64 / 100.0;
        let p = s.particles_mut();
        p.positions_mut()[0] = c + Vector::from_angle(a).rotate(r0);
        p.angles_mut()[0] = th0[0] + a;
        p.angles_mut()[1] = th0[1] + a;
        s.compute_forces(Dashpots::Off).unwrap();
    }
    assert!((s.contacts()[0].xi_roll - xi_r0).abs() < 1e-15);
}

#[test]
fn the_rolling_energy_is_the_work_of_the_rolling_torque() {
    let (r1, r2) = (1.0, 1.0);
    let energy_at = |theta: f64| {
        let mut s = pair(r1, r2, 1.96, law(0.0));
        s.compute_forces(Dashpots::Off).unwrap();
        s.particles_mut().angles_mut()[0] += theta;
        s.compute_forces(Dashpots::Off).unwrap();
        (s.elastic_energy(), s.particles().torques()[0])
    };
    let (theta, h) = (0.01, 1e-6);
    let de = (energy_at(theta + h).0 - energy_at(theta - h).0) / (2.0 * h);
    let torque = energy_at(theta).1;
    assert!(
        (de + torque).abs() < 1e-9 * torque.abs(),
        "dE/dθ = {de}, T = {torque}"
    );
}

#[test]
fn rolling_torques_of_a_spun_packing_equal_lammps_to_rounding() {
    let mut d = read_data_file(data("pack2k.data")).unwrap();
    d.particles.stop();
    let ids = d.ids.clone();
    let mut sys = System::new(d.cell, d.particles, law(0.0), 0.3).unwrap();
    let dump = read_dump("lammps-rolling/dump.rolling_K20");
    let (start, end) = (&dump[&0], &dump[&20]);
    sys.compute_forces(Dashpots::Off).unwrap();
    // ω = 0.02 sin(1.7 id), as LAMMPS stored it; 20 steps of Δθ = ω dt.
    let omega: Vec<f64> = ids.iter().map(|&id| start.get(id, "omegaz")).collect();
    for (&id, &w) in ids.iter().zip(&omega) {
        assert_eq!(w, 0.02 * (1.7 * id as f64).sin());
    }
    for _ in 0..20 {
        for (t, w) in sys.particles_mut().angles_mut().iter_mut().zip(&omega) {
            *t += 0.1 * w;
        }
        sys.compute_forces(Dashpots::Off).unwrap();
    }
    // At the cap |M| = R* μ_r f_n (k_n = 1: f_n = δ).
    let radii = sys.particles().radii().to_vec();
    let capped = sys
        .contacts()
        .iter()
        .filter(|c| {
            let (ri, rj) = (radii[c.i as usize], radii[c.j as usize]);
            let cap = ri * rj / (ri + rj) * 0.1 * c.fn_;
            (c.rolling_torque.abs() - cap).abs() <= 1e-12 * cap
        })
        .count();
    assert_eq!(capped, 1470, "contacts at the rolling cap (LAMMPS: 1470)");
    let (df, dt) = differences(&sys, &ids, end);
    // Rounding: the overlaps come from coordinates of up to 86 (ε·86 ≈
    // 1e-14 absolute) against forces of up to 0.2.
    eprintln!("differences: forces {df:e}, torques {dt:e} of the largest");
    assert!(df < 5e-13, "forces differ by {df:e} of the largest");
    assert!(dt < 5e-13, "torques differ by {dt:e} of the largest");
}
