//! Tangential history through rebuilds, wraps, flips and affine steps.

use dem_box::Cell;
use dem_core::{ContactParams, Dashpots, Particles, System, Vector};

fn params() -> ContactParams {
    ContactParams::default().without_damping()
}

fn system(cell: Cell, pos: [Vector; 2], radii: [f64; 2]) -> System {
    let p = Particles::new(pos.to_vec(), radii.to_vec()).unwrap();
    System::new(cell, p, params(), 0.3).unwrap()
}

fn xi(sys: &System) -> f64 {
    let c = sys.contacts();
    assert_eq!(c.len(), 1);
    c[0].xi
}

/// Two touching disks whose spring was loaded by a tangential move.
fn loaded_pair() -> System {
    let mut s = system(
        Cell::square(20.0).unwrap(),
        [Vector::new(10.0, 10.0), Vector::new(11.9, 10.0)],
        [1.0; 2],
    );
    s.compute_forces(Dashpots::Off).unwrap();
    s.particles_mut().positions_mut()[0].y += 0.01;
    s.compute_forces(Dashpots::Off).unwrap();
    s
}

#[test]
fn survives_a_rebuild() {
    let mut s = loaded_pair();
    let before = xi(&s);
    assert!(before.abs() > 1e-3);
    let f_before = s.particles().forces().to_vec();
    let builds = s.neighbors().builds();
    s.rebuild_neighbors().unwrap();
    assert_eq!(s.neighbors().builds(), builds + 1);
    s.compute_forces(Dashpots::Off).unwrap();
    assert_eq!(xi(&s), before);
    assert_eq!(s.particles().forces(), &f_before[..]);
}

/// Moves disk 0 of `s` tangentially in `steps` steps, rebuilding every step,
/// and returns the spring after each.
fn drive(s: &mut System, step: Vector, steps: usize) -> Vec<f64> {
    (0..steps)
        .map(|_| {
            s.particles_mut().positions_mut()[0] += step;
            s.particles_mut().positions_mut()[1] += 0.5 * step;
            s.rebuild_neighbors().unwrap();
            s.compute_forces(Dashpots::Off).unwrap();
            xi(s)
        })
        .collect()
}

#[test]
fn survives_a_wrap_across_the_boundary() {
    let l = 20.0;
    let sep = Vector::new(0.3, 1.85);
    // Reference pair in the middle; test pair straddling the x boundary.
    let mut mid = system(
        Cell::square(l).unwrap(),
        [Vector::new(10.0, 10.0) + sep, Vector::new(10.0, 10.0)],
        [1.0; 2],
    );
    let mut edge = system(
        Cell::square(l).unwrap(),
        [Vector::new(19.8, 10.0) + sep, Vector::new(19.8, 10.0)],
        [1.0; 2],
    );
    mid.compute_forces(Dashpots::Off).unwrap();
    edge.compute_forces(Dashpots::Off).unwrap();
    let step = Vector::new(0.01, 0.0);
    let a = drive(&mut mid, step, 60);
    let b = drive(&mut edge, step, 60);
    assert!(
        edge.particles().images().iter().any(|n| n.x != 0),
        "the disks must have wrapped"
    );
    assert!(a.last().unwrap().abs() > 1e-2);
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() < 1e-12, "{x} vs {y}");
    }
}

#[test]
fn survives_a_lees_edwards_flip() {
    // Pair straddling the y boundary of a small cell, sheared past tilt = lx/2,
    // against the same pair in a cell too wide to flip.
    let sep = Vector::new(-0.6, 1.8);
    let mut small = system(
        Cell::square(10.0).unwrap(),
        [Vector::new(5.0, 0.5), Vector::new(5.0, 0.5) - sep],
        [1.0; 2],
    );
    let mut wide = system(
        Cell::rectangular(400.0, 10.0).unwrap(),
        [Vector::new(200.0, 5.0), Vector::new(200.0, 5.0) - sep],
        [1.0; 2],
    );
    small.compute_forces(Dashpots::Off).unwrap();
    wide.compute_forces(Dashpots::Off).unwrap();
    let mut flips = 0;
    for _ in 0..70 {
        let m = small.deform(|c| c.simple_shear(0.01)).unwrap();
        flips += usize::from(m.flip.is_some());
        wide.deform(|c| c.simple_shear(0.01)).unwrap();
        small.compute_forces(Dashpots::Off).unwrap();
        wide.compute_forces(Dashpots::Off).unwrap();
        let (a, b) = (xi(&small), xi(&wide));
        assert!((a - b).abs() < 1e-12, "{a} vs {b}");
    }
    assert_eq!(flips, 1, "the small cell must have flipped once");
    assert!(xi(&wide).abs() > 1e-2);
}

#[test]
fn affine_pure_shear_loads_the_spring() {
    let alpha: f64 = 0.6;
    let d = 1.9;
    let l = d * Vector::new(alpha.cos(), alpha.sin());
    let c = Vector::new(25.0, 25.0);
    let mut s = system(Cell::square(50.0).unwrap(), [c + l, c], [1.0; 2]);
    s.compute_forces(Dashpots::Off).unwrap();
    assert_eq!(xi(&s), 0.0);
    let e = 1e-3;
    let map = s
        .deform(|cell| cell.pure_shear_to_aspect(1.0 / (1.0f64 + e).powi(2)))
        .unwrap();
    s.compute_forces(Dashpots::Off).unwrap();
    let l2 = map.apply(l);
    // Hand-computed: the branch vector turns by Δφ, the contact points move by d Δφ.
    let dphi = l2.y.atan2(l2.x) - alpha;
    let expected = l2.length() * dphi;
    let got = xi(&s);
    assert!((got - expected).abs() < 1e-15, "{got} vs {expected}");
    // First order: t·(F − I) l = −d e sin 2α.
    let first_order = -d * e * (2.0 * alpha).sin();
    assert!(
        (got - first_order).abs() < 3.0 * e * e * d,
        "{got} vs {first_order}"
    );
    // It is a real load: the tangential force is −k_t ξ.
    assert!((s.contacts()[0].ft + 0.5 * got).abs() < 1e-15);
}

#[test]
fn ends_when_the_overlap_ends() {
    let mut s = loaded_pair();
    assert!(xi(&s).abs() > 0.0);
    s.particles_mut().positions_mut()[0].x -= 0.2; // separate
    s.compute_forces(Dashpots::Off).unwrap();
    assert!(s.contacts().is_empty());
    s.particles_mut().positions_mut()[0].x += 0.2; // touch again: fresh spring
    s.compute_forces(Dashpots::Off).unwrap();
    assert_eq!(xi(&s), 0.0);
}
