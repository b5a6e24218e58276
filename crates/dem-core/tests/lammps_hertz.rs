//! The Hertz–Mindlin law against LAMMPS `pair granular hertz/material …
//! tangential mindlin NULL … damping mass_velocity` on the LAMMPS packing
//! `pack2k.data` (dumps in `tests/data/lammps-hertz`, made by its `run.sh`
//! with LAMMPS 29 Sep 2021; its README has the runs and the formulas).
//!
//! - Static packing (no history): the per-disk forces equal LAMMPS's to
//!   rounding, the torques are zero in both.
//! - Prescribed affine simple shear (constant velocities v_x ∝ y, no
//!   rotation) for K steps of K·dt = 2, so that the Mindlin springs load and
//!   some contacts slide: the positions are LAMMPS's bit for bit, and the
//!   forces and torques approach LAMMPS's at first order in dt. They cannot
//!   agree to rounding: LAMMPS integrates ξ from the end-of-step velocity
//!   (a rectangle rule, and a new contact starts with a whole step's
//!   v_t dt), softshear from the arc the contact turned through.

mod common;

use common::{data, differences, read_dump};
use dem_core::lammps::read_data_file;
use dem_core::{ContactLaw, ContactParams, Dashpots, System};

/// The law of the LAMMPS runs: E = 1.365, ν = 0.3 (k_n = 1 to rounding,
/// k_t = 21/17), μ = 0.5, no damping.
fn law() -> ContactParams {
    let p = ContactParams::hertz_mindlin(1.365, 0.3, 0.5).unwrap();
    assert_eq!(p.law, ContactLaw::HertzMindlin);
    assert!((p.kn - 1.0).abs() < 1e-15 && (p.kt() - 21.0 / 17.0).abs() < 1e-15);
    p
}

/// The packing at rest with the LAMMPS law, and its atom ids.
fn packing() -> (System, Vec<u64>) {
    let mut d = read_data_file(data("pack2k.data")).unwrap();
    d.particles.stop();
    let ids = d.ids.clone();
    (System::new(d.cell, d.particles, law(), 0.3).unwrap(), ids)
}

#[test]
fn hertz_forces_of_the_static_packing_equal_lammps_to_rounding() {
    let (mut sys, ids) = packing();
    let totals = sys.compute_forces(Dashpots::Off).unwrap();
    assert!(totals.contacts > 3000, "{} contacts", totals.contacts);
    let dump = read_dump("lammps-hertz/dump.static");
    let (df, _) = differences(&sys, &ids, &dump[&0]);
    assert!(df < 1e-13, "forces differ by {df:e} of the largest");
    assert!(sys.particles().torques().iter().all(|&t| t == 0.0));
    for &id in &ids {
        assert_eq!(dump[&0].get(id, "tqz"), 0.0);
    }
}

/// Runs the prescribed shear of `dump.sheared_K{k}` (x += dt v_x per step,
/// LAMMPS's `nve/noforce` arithmetic, forces evaluated after every drift)
/// and returns the force and torque differences at step K.
fn sheared(k: u64) -> (f64, f64) {
    let (mut sys, ids) = packing();
    let dump = read_dump(&format!("lammps-hertz/dump.sheared_K{k}"));
    let dt: f64 = format!("{}", 2.0 / k as f64).parse().unwrap();
    let vx: Vec<f64> = ids.iter().map(|&id| dump[&0].get(id, "vx")).collect();
    sys.compute_forces(Dashpots::Off).unwrap();
    // The step-0 forces are the static ones.
    assert!(differences(&sys, &ids, &dump[&0]).0 < 1e-13);
    for _ in 0..k {
        for (r, v) in sys.particles_mut().positions_mut().iter_mut().zip(&vx) {
            r.x += dt * v;
        }
        sys.compute_forces(Dashpots::Off).unwrap();
    }
    let end = &dump[&k];
    for (i, &id) in ids.iter().enumerate() {
        let r = sys.particles().positions()[i];
        assert_eq!(
            (r.x.to_bits(), r.y.to_bits()),
            (end.get(id, "x").to_bits(), end.get(id, "y").to_bits()),
            "atom {id}"
        );
    }
    let sliding = sys.contacts().iter().filter(|c| c.sliding).count();
    assert!(sliding > 100, "only {sliding} contacts slide at K = {k}");
    differences(&sys, &ids, end)
}

#[test]
fn mindlin_forces_of_a_sheared_packing_converge_to_lammps_at_first_order_in_dt() {
    let d: Vec<(f64, f64)> = [20, 200, 2000].map(sheared).to_vec();
    eprintln!("force and torque differences at K = 20, 200, 2000: {d:?}");
    for w in d.windows(2) {
        // First order: ten times the steps, a tenth of the difference.
        let (force_ratio, torque_ratio) = (w[0].0 / w[1].0, w[0].1 / w[1].1);
        assert!(
            (5.0..20.0).contains(&force_ratio),
            "force ratio {force_ratio}"
        );
        assert!(
            (5.0..20.0).contains(&torque_ratio),
            "torque ratio {torque_ratio}"
        );
    }
    // LAMMPS's own K = 200 and K = 2000 forces differ by 6.8e-5 of the
    // largest (its README): at K = 2000 the two codes are closer than that.
    assert!(d[2].0 < 6.8e-5 && d[2].1 < 1.9e-4, "{:?}", d[2]);
}
