//! The stress servo: a frictionless triangular crystal of linear springs
//! compressed along y at constant lateral stress has the crystal's
//! analytic Young modulus E = 2k/√3 and Poisson ratio ν = 1/3 (Lamé
//! λ = μ = √3 k/4 in 2D); and a random frictional packing is held within
//! the tolerance at every step.

use dem_box::Cell;
use dem_core::{ContactParams, Particles, System, Vector};
use dem_relax::{Fire, FireParams};
use softshear::stress_control::{AxisTarget, affine_modulus, hold_x_stress};

/// A triangular crystal of `nx` × `ny` disks of radius 1 at spacing
/// a = 2 − δ₀, frictionless linear springs k_n = 1.
fn crystal(nx: usize, ny: usize, overlap: f64) -> System {
    let a = 2.0 - overlap;
    let h = a * 3f64.sqrt() / 2.0;
    let mut pos = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let shift = if j % 2 == 1 { 0.5 * a } else { 0.0 };
            pos.push(Vector::new(
                i as f64 * a + shift + 0.25,
                j as f64 * h + 0.25,
            ));
        }
    }
    let p = Particles::new(pos, vec![1.0; nx * ny]).unwrap();
    let cell = Cell::rectangular(nx as f64 * a, ny as f64 * h).unwrap();
    let law = ContactParams {
        mu: 0.0,
        ..ContactParams::default().without_damping()
    };
    System::new(cell, p, law, 0.3).unwrap()
}

fn fire(sys: &mut System) -> softshear::Result<dem_relax::RelaxReport> {
    Fire::new(FireParams::default())
        .unwrap()
        .relax(sys)
        .map_err(|source| softshear::Error::Relax {
            stage: "test".into(),
            source,
        })
}

#[test]
fn a_crystal_at_constant_lateral_stress_has_the_analytic_modulus_and_poisson_ratio() {
    // δ₀ = 4e-3 keeps every contact closed under the lateral expansion
    // ν ε a ≈ 7e-5 of the whole loading.
    let mut sys = crystal(12, 14, 4e-3);
    let s0 = sys.stress().tensor;
    // Isotropic, six contacts per disk.
    assert!((s0[0][0] - s0[1][1]).abs() < 1e-12 * s0[0][0]);
    assert_eq!(sys.contacts().len(), 3 * 12 * 14);
    let (lx0, ly0) = (sys.cell().lx(), sys.cell().ly());
    let target = AxisTarget {
        stress: s0[0][0],
        tolerance: 1e-9,
        max_trials: 20,
    };
    let steps = 10;
    let de = 1e-5;
    let mut trials = 0;
    for k in 1..=steps {
        let ly = ly0 * (1.0 - k as f64 * de);
        let lambda = ly / sys.cell().ly();
        sys.deform(|c| c.stretch_axes(1.0, lambda)).unwrap();
        let r = hold_x_stress(&mut sys, &target, fire, || format!("step {k}")).unwrap();
        assert!((r.stress - target.stress).abs() <= 1e-9 * target.stress);
        trials += r.trials;
    }
    // The secant servo needs few trials per step.
    assert!(trials <= 4 * steps, "{trials} trials");
    let s = sys.stress().tensor;
    let eps_y = 1.0 - sys.cell().ly() / ly0;
    let eps_x = sys.cell().lx() / lx0 - 1.0;
    let modulus = (s[1][1] - s0[1][1]) / eps_y;
    let poisson = eps_x / eps_y;
    eprintln!("ε_y {eps_y:e} ε_x {eps_x:e} σ0 {s0:?} σ {s:?} trials {trials}");
    let e = 2.0 / 3f64.sqrt();
    // Corrections: the prestress (geometric stiffness f₀/(k a) = δ₀/a =
    // 2e-3) and the finite strain (1e-4).
    assert!(
        (modulus - e).abs() < 5e-3 * e,
        "E = {modulus}, analytic {e}"
    );
    assert!((poisson - 1.0 / 3.0).abs() < 5e-3, "ν = {poisson}");
    // σ_xx held, σ_xy zero by symmetry.
    assert!((s[0][0] - s0[0][0]).abs() <= 1e-9 * s0[0][0]);
    assert!(s[0][1].abs() < 1e-12 * s[1][1]);
}

#[test]
fn the_affine_modulus_of_the_crystal_is_its_c11() {
    // C11 = λ + 2μ = 3√3 k/4 for the triangular crystal; the affine
    // modulus of a crystal is exact (no non-affine relaxation).
    let sys = crystal(8, 10, 1e-6);
    let m = affine_modulus(&sys);
    let c11 = 3.0 * 3f64.sqrt() / 4.0;
    assert!((m - c11).abs() < 1e-5 * c11, "M = {m}, C11 = {c11}");
}
