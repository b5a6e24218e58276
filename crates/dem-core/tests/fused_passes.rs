//! The passes fused into the force evaluation's packing pass give exactly
//! what separate passes give: `drift_and_compute_forces` against a drift
//! loop plus `compute_forces`, and `run_dynamics` against velocity Verlet
//! written out step by step here, bit for bit, through neighbour rebuilds,
//! on one and two threads (4 000 disks: above the serial threshold); and an
//! update sees every disk once, with its own index.

mod common;

use dem_core::{ContactParams, Dashpots, DynamicsParams, System, Vector};

fn moving_system() -> System {
    let cell = common::square_for(4000, 0.86);
    let mut sys = common::random_system(cell, 4000, 5, ContactParams::default());
    let v = sys.particles_mut().view_mut();
    for i in 0..v.vel.len() {
        v.vel[i] = Vector::new((i % 11) as f64 * 0.04 - 0.2, (i % 7) as f64 * 0.05 - 0.15);
        v.omega[i] = (i % 5) as f64 * 0.02 - 0.04;
    }
    sys
}

/// Bits of every position, angle, force, torque and spring.
fn bits(sys: &System) -> Vec<u64> {
    let p = sys.particles();
    let vec2 = |v: &[Vector]| {
        v.iter()
            .flat_map(|x| [x.x.to_bits(), x.y.to_bits()])
            .collect::<Vec<_>>()
    };
    let mut out = vec2(p.positions());
    out.extend(vec2(p.velocities()));
    out.extend(vec2(p.forces()));
    out.extend(p.angles().iter().map(|x| x.to_bits()));
    out.extend(p.angular_velocities().iter().map(|x| x.to_bits()));
    out.extend(p.torques().iter().map(|x| x.to_bits()));
    out.extend(sys.neighbors().pairs().map(|s| s.xi.to_bits()));
    out
}

fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

#[test]
fn fused_drift_equals_drift_then_forces() {
    for threads in [1, 2] {
        let (fused, separate) = on_threads(threads, || {
            let mut a = moving_system();
            let mut b = a.clone();
            a.compute_forces(Dashpots::Off).unwrap();
            b.compute_forces(Dashpots::Off).unwrap();
            let builds = a.neighbors().builds();
            for _ in 0..60 {
                a.drift_and_compute_forces(0.08, Dashpots::Off).unwrap();
                let v = b.particles_mut().view_mut();
                for i in 0..v.pos.len() {
                    v.pos[i] += 0.08 * v.vel[i];
                    v.theta[i] += 0.08 * v.omega[i];
                }
                b.compute_forces(Dashpots::Off).unwrap();
            }
            assert!(a.neighbors().builds() > builds + 1, "the run must rebuild");
            assert_eq!(a.neighbors().builds(), b.neighbors().builds());
            (bits(&a), bits(&b))
        });
        assert!(fused == separate, "{threads} threads");
    }
}

#[test]
fn fused_velocity_verlet_equals_separate_passes() {
    let (dt, drag) = (0.05, 0.3);
    for threads in [1, 2] {
        let (fused, separate) = on_threads(threads, || {
            let mut a = moving_system();
            let mut b = a.clone();
            a.compute_forces(Dashpots::On).unwrap();
            b.compute_forces(Dashpots::On).unwrap();
            let builds = a.neighbors().builds();
            let dp = DynamicsParams {
                dt,
                drag,
                dashpots: Dashpots::On,
            };
            a.run_dynamics(&dp, 40).unwrap();
            a.run_dynamics(&dp, 1).unwrap();
            let half_kick = |s: &mut System| {
                let v = s.particles_mut().view_mut();
                for i in 0..v.pos.len() {
                    v.vel[i] = v.vel[i] + 0.5 * dt * (v.force[i] / v.mass[i] - drag * v.vel[i]);
                    v.omega[i] =
                        v.omega[i] + 0.5 * dt * (v.torque[i] / v.inertia[i] - drag * v.omega[i]);
                }
            };
            for _ in 0..41 {
                half_kick(&mut b);
                let v = b.particles_mut().view_mut();
                for i in 0..v.pos.len() {
                    v.pos[i] += dt * v.vel[i];
                    v.theta[i] += dt * v.omega[i];
                }
                b.compute_forces(Dashpots::On).unwrap();
                half_kick(&mut b);
            }
            assert!(a.neighbors().builds() > builds, "the run must rebuild");
            (bits(&a), bits(&b))
        });
        assert!(fused == separate, "{threads} threads");
    }
}

#[test]
fn an_update_sees_every_disk_once_with_its_own_index() {
    // A fresh system (its list built after the update) and one with a list.
    for (threads, fresh) in [(1, true), (1, false), (2, true), (2, false)] {
        let (vel, theta) = on_threads(threads, || {
            let mut sys = moving_system();
            if !fresh {
                sys.compute_forces(Dashpots::Off).unwrap();
            }
            // Writes its index into every disk's velocity and adds 1 to its
            // angle: a disk updated twice, or with another index, shows.
            let mark = |first: usize, q: &mut dem_core::ParticlesMut<'_>| {
                for k in 0..q.len() {
                    q.vel[k] = Vector::new((first + k) as f64, 0.0);
                    q.theta[k] += 1.0;
                }
            };
            let before: Vec<f64> = sys.particles().angles().to_vec();
            sys.update_and_compute_forces(Some(&mark), Dashpots::Off)
                .unwrap();
            let p = sys.particles();
            let turned: Vec<f64> = p.angles().iter().zip(&before).map(|(a, b)| a - b).collect();
            (p.velocities().to_vec(), turned)
        });
        for (i, (v, t)) in vel.iter().zip(&theta).enumerate() {
            assert_eq!(
                (v.x, *t),
                (i as f64, 1.0),
                "{threads} threads, fresh {fresh}, disk {i}"
            );
        }
    }
}
