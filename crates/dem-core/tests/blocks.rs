//! The block-decomposed force evaluation: forces equal a direct per-contact
//! sum, and runs with rebuilds are bit-identical on 1, 2 and 3 threads, for
//! spatially ordered disks (few cross-block pairs) and random order (many).

mod common;

use dem_core::{ContactParams, Dashpots, DynamicsParams, System, Vector};

/// `n` random disks, renumbered in rows (spatially coherent) if `sorted`.
fn system(n: usize, sorted: bool) -> System {
    let cell = common::square_for(n, 0.88);
    let p = common::random_particles(&cell, n, 11);
    let (pos, rad) = (p.positions().to_vec(), p.radii().to_vec());
    let mut order: Vec<usize> = (0..n).collect();
    if sorted {
        order.sort_by_key(|&i| ((pos[i].y / 2.5) as i64, (pos[i].x * 1e6) as i64));
    }
    let p = dem_core::Particles::new(
        order.iter().map(|&i| pos[i]).collect(),
        order.iter().map(|&i| rad[i]).collect(),
    )
    .unwrap();
    let mut sys = System::new(cell, p, ContactParams::default(), 0.3).unwrap();
    let v = sys.particles_mut().view_mut();
    for i in 0..v.vel.len() {
        v.vel[i] = Vector::new((i % 7) as f64 * 0.02 - 0.06, (i % 5) as f64 * 0.02 - 0.04);
        v.omega[i] = (i % 3) as f64 * 0.03 - 0.03;
    }
    sys
}

/// Forces and torques summed contact by contact, from the stored springs.
fn direct_sums(sys: &System) -> (Vec<Vector>, Vec<f64>) {
    let p = sys.particles();
    let mut f = vec![Vector::ZERO; p.len()];
    let mut t = vec![0.0; p.len()];
    for c in common::recomputed_contacts(sys) {
        let v = c.force.vector(&c.geometry);
        f[c.i] += v;
        f[c.j] -= v;
        t[c.i] -= c.geometry.lever_i * c.force.ft;
        t[c.j] -= c.geometry.lever_j * c.force.ft;
    }
    (f, t)
}

#[test]
fn forces_equal_direct_contact_sums() {
    for sorted in [true, false] {
        let mut sys = system(5000, sorted);
        let dp = DynamicsParams {
            dt: 0.05,
            drag: 0.1,
            dashpots: Dashpots::On,
        };
        sys.compute_forces(Dashpots::On).unwrap();
        sys.run_dynamics(&dp, 30).unwrap();
        // Evaluate at the final velocities so both sums see the same inputs.
        sys.compute_forces(Dashpots::On).unwrap();
        let (f, t) = direct_sums(&sys);
        let p = sys.particles();
        let scale = f.iter().map(|x| x.length()).fold(0.0, f64::max);
        assert!(scale > 0.0);
        for i in 0..p.len() {
            assert!(
                (p.forces()[i] - f[i]).length() <= 1e-12 * scale,
                "sorted {sorted}, disk {i}: {:?} vs {:?}",
                p.forces()[i],
                f[i]
            );
            assert!((p.torques()[i] - t[i]).abs() <= 1e-12 * scale, "torque {i}");
        }
    }
}

fn run(threads: usize, sorted: bool, dashpots: Dashpots) -> (Vec<u64>, Vec<u64>, Vec<u64>, u64) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut sys = system(4000, sorted);
        let dp = DynamicsParams {
            dt: 0.05,
            drag: 0.05,
            dashpots,
        };
        sys.compute_forces(dashpots).unwrap();
        sys.run_dynamics(&dp, 150).unwrap();
        let p = sys.particles();
        (
            p.forces()
                .iter()
                .flat_map(|x| [x.x.to_bits(), x.y.to_bits()])
                .collect(),
            p.torques().iter().map(|x| x.to_bits()).collect(),
            sys.neighbors().pairs().map(|s| s.xi.to_bits()).collect(),
            sys.neighbors().builds(),
        )
    })
}

#[test]
fn bit_identical_on_one_two_and_three_threads_with_rebuilds() {
    for sorted in [true, false] {
        for dashpots in [Dashpots::On, Dashpots::Off] {
            let a = run(1, sorted, dashpots);
            assert!(a.3 > 2, "the run must rebuild the list");
            for threads in [2, 3] {
                assert!(
                    a == run(threads, sorted, dashpots),
                    "{threads} threads, sorted {sorted}"
                );
            }
        }
    }
}
