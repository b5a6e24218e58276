//! What loads a tangential spring at an affine cell step: the affine turn of
//! the branch vector (`System::deform` alone), or nothing until the
//! relaxation moves the disks (`System::rereference_springs` after it).

use dem_box::Cell;
use dem_core::{ContactParams, Dashpots, Particles, System, Vector};
use proptest::prelude::*;

/// Two touching unit disks whose branch vector r_i − r_j is `b`.
fn pair(b: Vector) -> System {
    let centre = Vector::new(10.0, 10.0);
    let p = Particles::new(vec![centre + 0.5 * b, centre - 0.5 * b], vec![1.0, 1.0]).unwrap();
    let mut sys = System::new(
        Cell::square(20.0).unwrap(),
        p,
        ContactParams::default(),
        0.3,
    )
    .unwrap();
    sys.compute_forces(Dashpots::Off).unwrap();
    assert_eq!(sys.history().len(), 1, "the disks touch");
    assert_eq!(sys.history()[0].xi, 0.0, "a new contact starts unloaded");
    sys
}

/// The branch vector after pure shear from a square cell to aspect `a` at
/// constant area: x scaled by 1/√a, y by √a.
fn sheared(b: Vector, a: f64) -> Vector {
    Vector::new(b.x / a.sqrt(), b.y * a.sqrt())
}

proptest! {
    #[test]
    fn an_affine_step_loads_the_arc_and_a_rereferenced_one_nothing(
        angle in 0.0..std::f64::consts::TAU,
        d in 1.85..1.99f64,
        a in 0.995..1.005f64,
    ) {
        let b = d * Vector::from_angle(angle);
        let b1 = sheared(b, a);
        // Δξ = d′ Δφ: the arc the branch vector turned through, at its new
        // length (no rotations).
        let turn = b.perp_dot(b1).atan2(b.dot(b1));
        let expected = b1.length() * turn;

        let mut affine = pair(b);
        affine.deform(|c| c.pure_shear_to_aspect(a)).unwrap();
        affine.compute_forces(Dashpots::Off).unwrap();
        let xi = affine.history()[0].xi;
        // Positions near 10 carry rounding of ~1e-15, so ξ matches to
        // ~1e-15 absolute; the chord t·Δr instead of the arc would be off by
        // ~d Δφ³/6 ≈ 1e-10.
        prop_assert!(
            (xi - expected).abs() <= 1e-14,
            "ξ = {xi}, hand value {expected}"
        );

        let mut relaxation_only = pair(b);
        relaxation_only.deform(|c| c.pure_shear_to_aspect(a)).unwrap();
        relaxation_only.rereference_springs();
        relaxation_only.compute_forces(Dashpots::Off).unwrap();
        prop_assert_eq!(relaxation_only.history()[0].xi, 0.0);
    }
}

#[test]
fn rereferencing_keeps_the_spring_and_only_drops_the_step() {
    let b = 1.9 * Vector::from_angle(0.7);
    let mut sys = pair(b);
    // Load the spring with a first affine step, then re-reference a second.
    sys.deform(|c| c.pure_shear_to_aspect(0.998)).unwrap();
    sys.compute_forces(Dashpots::Off).unwrap();
    let loaded = sys.history()[0].xi;
    assert!(loaded.abs() > 1e-4, "the first step loads ξ = {loaded}");
    sys.deform(|c| c.pure_shear_to_aspect(0.996)).unwrap();
    sys.rereference_springs();
    sys.compute_forces(Dashpots::Off).unwrap();
    assert_eq!(sys.history()[0].xi, loaded);
}
