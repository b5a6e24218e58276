//! The neighbour list finds exactly the contacts of a brute-force search.

mod common;

use std::collections::BTreeSet;

use dem_box::{Cell, aspect_from_strain};
use dem_core::{ContactParams, Dashpots, System};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// (i, j, rounded minimum-image vector) of every overlapping pair, O(N²).
fn brute_force_contacts(sys: &System) -> BTreeSet<(u32, u32, i64, i64)> {
    let p = sys.particles();
    let (pos, rad) = (p.positions(), p.radii());
    let mut out = BTreeSet::new();
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            let (d, _) = sys.cell().minimum_image(pos[i] - pos[j]);
            if d.length() < rad[i] + rad[j] {
                out.insert((
                    i as u32,
                    j as u32,
                    (d.x * 1e6).round() as i64,
                    (d.y * 1e6).round() as i64,
                ));
            }
        }
    }
    out
}

fn list_contacts(sys: &System) -> BTreeSet<(u32, u32, i64, i64)> {
    sys.contacts()
        .iter()
        .map(|c| {
            (
                c.i,
                c.j,
                (c.branch.x * 1e6).round() as i64,
                (c.branch.y * 1e6).round() as i64,
            )
        })
        .collect()
}

fn check_cell(cell: Cell, seed: u64) {
    let mut sys = common::random_system(cell, 600, seed, ContactParams::default());
    let mut rng = ChaCha8Rng::seed_from_u64(seed + 1);
    let builds0 = sys.neighbors().builds();
    for step in 0..60 {
        sys.compute_forces(Dashpots::Off).unwrap();
        let bf = brute_force_contacts(&sys);
        assert!(!bf.is_empty());
        assert_eq!(list_contacts(&sys), bf, "step {step}");
        common::jiggle(&mut sys, 0.05, &mut rng);
    }
    assert!(
        sys.neighbors().builds() > builds0 + 3,
        "moves must trigger rebuilds"
    );
}

#[test]
fn rectangular_cell() {
    check_cell(Cell::rectangular(50.0, 35.0).unwrap(), 1);
}

#[test]
fn pure_sheared_cell() {
    let mut cell = Cell::square(42.0).unwrap();
    cell.pure_shear_to_aspect(aspect_from_strain(0.4)).unwrap();
    check_cell(cell, 2);
}

#[test]
fn tilted_cell() {
    check_cell(Cell::new(45.0, 40.0, -21.0).unwrap(), 3);
}

#[test]
fn small_cell_uses_all_images() {
    // Fewer than three bins per axis: the all-images path must agree too.
    check_cell_small(Cell::new(7.5, 6.5, 3.0).unwrap(), 4);
}

fn check_cell_small(cell: Cell, seed: u64) {
    let mut sys = common::random_system(cell, 12, seed, ContactParams::default());
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..30 {
        sys.compute_forces(Dashpots::Off).unwrap();
        assert_eq!(list_contacts(&sys), brute_force_contacts(&sys));
        common::jiggle(&mut sys, 0.2, &mut rng);
    }
}

#[test]
fn deformation_steps_trigger_rebuilds_and_stay_exact() {
    let cell = common::square_for(800, 0.82);
    let mut sys = common::random_system(cell, 800, 9, ContactParams::default());
    for k in 1..=40 {
        sys.deform(|c| c.pure_shear_to_strain(0.01 * k as f64))
            .unwrap();
        sys.deform(|c| c.simple_shear(0.02)).unwrap();
        sys.compute_forces(Dashpots::Off).unwrap();
        assert_eq!(list_contacts(&sys), brute_force_contacts(&sys), "step {k}");
    }
    assert!(sys.neighbors().builds() > 5);
}

#[test]
fn replacing_the_disks_by_larger_ones_rebuilds_the_list() {
    let mut sys = common::random_system(
        Cell::square(60.0).unwrap(),
        600,
        21,
        ContactParams::default(),
    );
    sys.compute_forces(Dashpots::Off).unwrap();
    let builds = sys.neighbors().builds();
    // Same positions, every radius 40 % larger: pairs far outside the old
    // cutoff now overlap.
    let p = sys.particles();
    let grown: Vec<f64> = p.radii().iter().map(|r| 1.4 * r).collect();
    let larger = dem_core::Particles::new(p.positions().to_vec(), grown).unwrap();
    *sys.particles_mut() = larger;
    sys.compute_forces(Dashpots::Off).unwrap();
    assert_eq!(sys.neighbors().builds(), builds + 1);
    let bf = brute_force_contacts(&sys);
    assert_eq!(list_contacts(&sys), bf);
}

#[test]
fn one_grown_disk_rebuilds_the_list_on_two_threads() {
    // Enough disks for the parallel packing pass (≥ 3 072), the grown disk
    // in its first chunk: the largest radius must come out of the reduction
    // over all chunks.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    pool.install(|| {
        let cell = common::square_for(3200, 0.8);
        let mut sys = common::random_system(cell, 3200, 22, ContactParams::default());
        sys.compute_forces(Dashpots::Off).unwrap();
        let builds = sys.neighbors().builds();
        let p = sys.particles();
        let mut radii = p.radii().to_vec();
        radii[7] = 2.0;
        let other = dem_core::Particles::new(p.positions().to_vec(), radii).unwrap();
        *sys.particles_mut() = other;
        sys.compute_forces(Dashpots::Off).unwrap();
        assert_eq!(sys.neighbors().builds(), builds + 1);
        assert_eq!(list_contacts(&sys), brute_force_contacts(&sys));
    });
}

/// z_i from the list (split between threads for this many disks) is the
/// count of each disk's brute-force contacts, on one thread and on two.
#[test]
fn contacts_per_disk_count_the_brute_force_contacts() {
    let cell = common::square_for(4_000, 0.9);
    let mut sys = common::random_system(cell, 4_000, 11, ContactParams::default());
    sys.compute_forces(Dashpots::Off).unwrap();
    let mut expect = vec![0u32; sys.particles().len()];
    for (i, j, _, _) in brute_force_contacts(&sys) {
        expect[i as usize] += 1;
        expect[j as usize] += 1;
    }
    assert!(expect.iter().sum::<u32>() > 1_000, "a dense packing");
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        assert_eq!(
            pool.install(|| sys.contacts_per_disk()),
            expect,
            "{threads} thread(s)"
        );
    }
}
