//! FIRE's contract: reports, errors, Δt_max, determinism.

use dem_box::Cell;
use dem_core::{ContactParams, Particles, System, Vector};
use dem_relax::{
    Fire, FireInertia, FireParams, MASS_REFRESH_INTERVAL, Mixing, RelaxError, Relaxer, StopReason,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `n` disks at random positions (overlapping) at packing fraction `phi`.
fn random_system(n: usize, phi: f64, seed: u64) -> System {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let radii: Vec<f64> = (0..n).map(|_| rng.random_range(0.8..1.2)).collect();
    let area: f64 = radii
        .iter()
        .map(|r| std::f64::consts::PI * r * r)
        .sum::<f64>()
        / phi;
    let l = area.sqrt();
    let pos = (0..n)
        .map(|_| Vector::new(rng.random::<f64>() * l, rng.random::<f64>() * l))
        .collect();
    let p = Particles::new(pos, radii).unwrap();
    System::new(Cell::square(l).unwrap(), p, ContactParams::default(), 0.3).unwrap()
}

#[test]
fn relaxes_a_dense_frictional_packing_to_the_criterion() {
    let mut sys = random_system(400, 0.88, 1);
    let fire = Fire::new(FireParams::default()).unwrap();
    let r = fire.relax(&mut sys).unwrap();
    assert_eq!(r.reason, StopReason::Converged);
    assert!(r.residuals.force <= 1e-8 && r.residuals.torque <= 1e-8);
    assert!(r.iterations > 10 && r.residuals.contacts > 400);
    // At rest, and a second relaxation has nothing to do.
    assert!(
        sys.particles()
            .velocities()
            .iter()
            .all(|v| *v == Vector::ZERO)
    );
    let again = fire.relax(&mut sys).unwrap();
    assert_eq!(again.iterations, 0);
    // The other mixings reach the criterion too.
    let mut sep = random_system(400, 0.88, 1);
    let separate = Fire::new(FireParams {
        mixing: Mixing::Separate,
        ..Default::default()
    })
    .unwrap();
    assert_eq!(
        separate.relax(&mut sep).unwrap().reason,
        StopReason::Converged
    );
    let mut other = random_system(400, 0.88, 1);
    let mw = Fire::new(FireParams {
        mixing: Mixing::MassWeighted,
        ..Default::default()
    })
    .unwrap();
    assert_eq!(mw.relax(&mut other).unwrap().reason, StopReason::Converged);
    // So do the disks' own masses.
    let mut own = random_system(400, 0.88, 1);
    let physical = Fire::new(FireParams {
        inertia: FireInertia::PHYSICAL,
        alpha_start: 0.25,
        ..Default::default()
    })
    .unwrap();
    let r = physical.relax(&mut own).unwrap();
    assert_eq!(r.reason, StopReason::Converged);
    assert!(r.residuals.force <= 1e-8 && r.residuals.torque <= 1e-8);
}

#[test]
fn fire_2_as_published_reaches_the_criterion_by_another_path() {
    // Half step back on, no initial delay, N_delay = 20: the options the
    // defaults leave off must still converge, and must change the path (a
    // knob that does nothing would give the default run's iterations and
    // positions).
    let mut sys = random_system(400, 0.88, 1);
    let default = Fire::new(FireParams::default())
        .unwrap()
        .relax(&mut sys)
        .unwrap();
    for params in [
        FireParams {
            half_step_back: true,
            ..Default::default()
        },
        FireParams {
            initial_delay: false,
            ..Default::default()
        },
        FireParams {
            half_step_back: true,
            n_delay: 20,
            ..Default::default()
        },
    ] {
        let mut other = random_system(400, 0.88, 1);
        let r = Fire::new(params).unwrap().relax(&mut other).unwrap();
        assert_eq!(r.reason, StopReason::Converged, "{params:?}");
        assert!(r.residuals.force <= 1e-8 && r.residuals.torque <= 1e-8);
        assert!(
            r.iterations != default.iterations
                || other.particles().positions() != sys.particles().positions(),
            "{params:?} relaxed exactly like the defaults"
        );
    }
}

#[test]
fn no_contacts_is_relaxed_by_definition() {
    let p = Particles::new(
        vec![Vector::new(1.0, 1.0), Vector::new(5.0, 5.0)],
        vec![1.0, 1.0],
    )
    .unwrap();
    let mut sys = System::new(
        Cell::square(10.0).unwrap(),
        p,
        ContactParams::default(),
        0.3,
    )
    .unwrap();
    let r = Fire::default().relax(&mut sys).unwrap();
    assert_eq!((r.reason, r.iterations), (StopReason::NoContacts, 0));
}

#[test]
fn running_out_of_iterations_is_an_error_with_the_report() {
    let mut sys = random_system(300, 0.9, 2);
    let fire = Fire::new(FireParams {
        max_iterations: 5,
        ..Default::default()
    })
    .unwrap();
    match fire.relax(&mut sys) {
        Err(RelaxError::NotConverged { report }) => {
            assert_eq!(report.iterations, 5);
            assert_eq!(report.reason, StopReason::IterationBudget);
            assert!(report.residuals.force > 1e-8);
        }
        other => panic!("expected NotConverged, got {other:?}"),
    }
}

#[test]
fn invalid_parameters_are_rejected() {
    for p in [
        FireParams {
            tolerance: 0.0,
            ..Default::default()
        },
        FireParams {
            f_dec: 1.5,
            ..Default::default()
        },
        FireParams {
            inertia: FireInertia::Physical {
                dt_max_factor: f64::NAN,
            },
            ..Default::default()
        },
        FireParams {
            inertia: FireInertia::Stiffness {
                dt_max_factor: -0.5,
            },
            ..Default::default()
        },
    ] {
        assert!(matches!(
            Fire::new(p),
            Err(RelaxError::InvalidParameter { .. })
        ));
    }
}

#[test]
fn dt_max_follows_the_stiffest_mode() {
    let sys = random_system(50, 0.5, 3);
    // Stiffness-scaled inertia: Δt_max = c/ω_loc with ω_loc² = k̄ z/m̃ = 1
    // for every disk with contacts.
    let mut touching = sys.clone();
    touching.compute_forces(dem_core::Dashpots::Off).unwrap();
    let (m, _) = FireInertia::STIFFNESS.masses(&touching);
    let params = *touching.params();
    let k_mean = 0.5 * params.kn * (1.0 + params.kt_ratio);
    let mut z = vec![0usize; m.len()];
    for c in touching.contacts() {
        z[c.i as usize] += 1;
        z[c.j as usize] += 1;
    }
    for (mi, &zi) in m.iter().zip(&z).filter(|(_, z)| **z > 0) {
        assert!(((k_mean * zi as f64 / mi).sqrt() - 1.0).abs() < 1e-15);
    }
    assert_eq!(FireParams::default().dt_max(&sys), 0.65);
    let p = FireParams {
        inertia: FireInertia::PHYSICAL,
        ..Default::default()
    };
    let m_min = sys
        .particles()
        .mass()
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    assert!((p.dt_max(&sys) - 0.35 * m_min.sqrt()).abs() < 1e-15);
    // Stiffer tangential springs (2 k_t > k_n) set the scale instead.
    let mut stiff = sys.clone();
    stiff
        .set_params(ContactParams {
            kt_ratio: 2.0,
            ..ContactParams::default()
        })
        .unwrap();
    assert!((p.dt_max(&stiff) - 0.35 * (m_min / 4.0).sqrt()).abs() < 1e-15);
}

#[test]
fn relaxation_is_bit_identical_on_one_and_two_threads() {
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut sys = random_system(20_000, 0.86, 4);
            let fire: &dyn Relaxer = &Fire::new(FireParams {
                max_iterations: 300,
                ..Default::default()
            })
            .unwrap();
            let _ = fire.relax(&mut sys);
            let p = sys.particles();
            let mut bits: Vec<u64> = p
                .positions()
                .iter()
                .flat_map(|r| [r.x.to_bits(), r.y.to_bits()])
                .collect();
            bits.extend(p.angles().iter().map(|t| t.to_bits()));
            bits.extend(sys.history().iter().map(|h| h.xi.to_bits()));
            bits
        })
    };
    assert!(run(1) == run(2));
}

#[test]
#[cfg(feature = "argmin")]
fn argmin_executor_reaches_the_same_state_as_relax() {
    use argmin::core::{Executor, State, TerminationReason, TerminationStatus};
    let sys = random_system(500, 0.88, 9);
    let mut direct = sys.clone();
    let report = Fire::default().relax(&mut direct).unwrap();
    let res = Executor::new(
        sys,
        dem_relax::FireSolver::new(FireParams::default()).unwrap(),
    )
    .configure(|s| s.max_iters(1_000_000))
    .run()
    .unwrap();
    assert_eq!(
        res.state().get_termination_status(),
        &TerminationStatus::Terminated(TerminationReason::SolverConverged)
    );
    assert_eq!(res.state().get_iter() as usize, report.iterations);
    assert!(res.state().get_cost() <= 1e-8);
    let via_argmin = res.problem.problem.unwrap();
    assert_eq!(
        via_argmin.particles().positions(),
        direct.particles().positions()
    );
}

#[test]
fn overlaps_at_the_rounding_level_count_as_relaxed() {
    // Two disks overlapping by 1e-13 in a large cell: the overlap is below
    // what the coordinates (≈ 200) resolve reliably, 32 ε L ≈ 2.8e-12.
    let c = Vector::new(200.0, 200.0);
    let p = Particles::new(vec![c, c + Vector::new(2.0 - 1e-13, 0.0)], vec![1.0, 1.0]).unwrap();
    let mut sys = System::new(
        Cell::square(400.0).unwrap(),
        p,
        ContactParams::default(),
        0.3,
    )
    .unwrap();
    let floor = dem_relax::effective_floor(&sys, 1e-14);
    assert!((floor - 32.0 * f64::EPSILON * 400.0).abs() < 1e-25);
    let r = Fire::default().relax(&mut sys).unwrap();
    // Relaxed by the floor, and reported as such: the relative residual
    // (max|F|/⟨f_n⟩ = 1) is far above the tolerance.
    assert_eq!((r.reason, r.iterations), (StopReason::ForceFloor, 0));
    // A real overlap is not mistaken for rounding.
    let p = Particles::new(vec![c, c + Vector::new(2.0 - 1e-6, 0.0)], vec![1.0, 1.0]).unwrap();
    let mut sys = System::new(
        Cell::square(400.0).unwrap(),
        p,
        ContactParams::default(),
        0.3,
    )
    .unwrap();
    let r = Fire::default().relax(&mut sys).unwrap();
    assert!(r.iterations > 0);
}

#[test]
fn stiffness_masses_count_every_disks_contacts() {
    // Dense random packing: disks with 0 … 7 contacts.
    let mut sys = random_system(600, 0.9, 11);
    sys.compute_forces(dem_core::Dashpots::Off).unwrap();
    let n = sys.particles().len();
    let mut z = vec![0usize; n];
    for c in sys.contacts() {
        z[c.i as usize] += 1;
        z[c.j as usize] += 1;
    }
    assert!(z.contains(&0) && z.iter().any(|&k| k >= 5));
    let p = *sys.params();
    let (kn, kt) = (p.kn, p.kn * p.kt_ratio);
    let (m, inr) = FireInertia::STIFFNESS.masses(&sys);
    for i in 0..n {
        let zi = z[i].max(1) as f64;
        let r = sys.particles().radii()[i];
        assert_eq!(m[i], 0.5 * (kn + kt) * zi, "disk {i}");
        assert!(
            (inr[i] - kt * r * r * zi).abs() <= 1e-15 * inr[i],
            "disk {i}"
        );
    }
    // The disks' own masses are just that.
    let (m, inr) = FireInertia::PHYSICAL.masses(&sys);
    assert_eq!(m, sys.particles().mass());
    assert_eq!(inr, sys.particles().inertia());
}

#[test]
fn stiffness_masses_follow_the_contacts_during_a_relaxation() {
    let mut sys = random_system(500, 0.86, 12);
    let fire = Fire::default();
    let mut state = fire.init(&mut sys).unwrap();
    let mut refreshed = 0;
    while fire.terminate(&state).is_none() && state.iteration < 400 {
        let (taken_at, taken_with) = (state.masses_iteration, state.masses_contacts);
        fire.next_iter(&mut sys, &mut state).unwrap();
        if state.masses_iteration == state.iteration {
            // Taken now: the masses of the current contacts, because their
            // number changed, and not sooner than the interval allows.
            refreshed += 1;
            let (m, inr) = FireInertia::STIFFNESS.masses(&sys);
            assert!(m == state.mass && inr == state.inertia);
            assert_eq!(state.masses_contacts, state.residuals.contacts);
            assert_ne!(state.masses_contacts, taken_with);
            assert!(state.iteration >= taken_at + MASS_REFRESH_INTERVAL);
        } else {
            // Not taken: the contact count is unchanged, or they were taken
            // less than the interval ago.
            assert_eq!(state.masses_iteration, taken_at);
            assert!(
                state.residuals.contacts == state.masses_contacts
                    || state.iteration < state.masses_iteration + MASS_REFRESH_INTERVAL,
                "iteration {}",
                state.iteration
            );
        }
    }
    assert!(refreshed > 5, "masses taken {refreshed} times");
}

#[test]
fn stiffness_masses_without_tangential_springs_relax() {
    // k_t = 0: no torques, and the rotational masses fall back to k_n R² z
    // (a zero moment of inertia would make T/I = 0/0).
    let mut sys = random_system(400, 0.88, 14);
    sys.set_params(dem_core::ContactParams {
        kt_ratio: 0.0,
        ..*sys.params()
    })
    .unwrap();
    sys.compute_forces(dem_core::Dashpots::Off).unwrap();
    let (m, inr) = FireInertia::STIFFNESS.masses(&sys);
    assert!(m.iter().chain(&inr).all(|&x| x > 0.0 && x.is_finite()));
    let r = Fire::default().relax(&mut sys).unwrap();
    assert_eq!(r.reason, StopReason::Converged);
    assert!(r.residuals.force <= 1e-8);
}

#[test]
fn a_state_used_on_another_system_is_an_error() {
    let fire = Fire::default();
    let mut a = random_system(300, 0.88, 15);
    let mut b = random_system(301, 0.88, 15);
    let mut state = fire.init(&mut a).unwrap();
    match fire.next_iter(&mut b, &mut state) {
        Err(RelaxError::StateMismatch {
            state_disks: 300,
            system_disks: 301,
        }) => {}
        other => panic!("expected StateMismatch, got {other:?}"),
    }
}

#[test]
fn the_static_state_does_not_depend_on_the_inertia() {
    // Frictionless, so the relaxed state is the nearby energy minimum
    // whatever dynamics reaches it: relax, compress by 1e-3, relax with
    // both inertias.
    let mut sys = random_system(800, 0.87, 13);
    sys.set_params(dem_core::ContactParams {
        mu: 0.0,
        ..*sys.params()
    })
    .unwrap();
    let fire = Fire::new(FireParams {
        tolerance: 1e-10,
        ..Default::default()
    })
    .unwrap();
    fire.relax(&mut sys).unwrap();
    sys.deform(|c| c.scale(1.0 / (1.0f64 + 1e-3).sqrt()))
        .unwrap();
    let mut own = sys.clone();
    fire.relax(&mut sys).unwrap();
    Fire::new(FireParams {
        inertia: FireInertia::PHYSICAL,
        ..fire.params
    })
    .unwrap()
    .relax(&mut own)
    .unwrap();
    let (p1, p2) = (sys.stress().pressure, own.stress().pressure);
    assert!(p1 > 0.0 && ((p1 - p2) / p1).abs() < 1e-9, "{p1} vs {p2}");
}

#[test]
fn relaxes_a_dense_hertz_mindlin_packing_with_masses_of_its_stiffness() {
    let mut sys = random_system(400, 0.88, 4);
    let law = ContactParams::hertz_mindlin(1.5, 0.25, 0.5).unwrap();
    sys.set_params(law).unwrap();
    sys.compute_forces(dem_core::Dashpots::Off).unwrap();
    // The stiffness-scaled masses use the tangent stiffnesses at the mean
    // contact radius ā = ⟨√(R* δ)⟩, computed here from the contact list.
    let radii = sys.particles().radii().to_vec();
    let contacts = sys.contacts();
    let a_mean = contacts
        .iter()
        .map(|c| {
            let (ri, rj) = (radii[c.i as usize], radii[c.j as usize]);
            (ri * rj / (ri + rj) * c.overlap).sqrt()
        })
        .sum::<f64>()
        / contacts.len() as f64;
    let k_mean = 0.5 * (1.5 * law.kn + law.kt()) * a_mean;
    let mut z = vec![0usize; radii.len()];
    for c in &contacts {
        z[c.i as usize] += 1;
        z[c.j as usize] += 1;
    }
    let (m, _) = FireInertia::STIFFNESS.masses(&sys);
    for (mi, &zi) in m.iter().zip(&z).filter(|(_, z)| **z > 0) {
        assert!((k_mean * zi as f64 / mi - 1.0).abs() < 1e-12);
    }
    let r = Fire::new(FireParams::default())
        .unwrap()
        .relax(&mut sys)
        .unwrap();
    assert_eq!(r.reason, StopReason::Converged);
    assert!(r.residuals.force <= 1e-8 && r.residuals.torque <= 1e-8);
    assert!(
        r.residuals.contacts > 400,
        "{} contacts",
        r.residuals.contacts
    );
    // At rest in force balance: the Hertz forces of the final contacts
    // balance on every disk (recomputed from the contact list).
    let mut net = vec![Vector::ZERO; radii.len()];
    for c in sys.contacts() {
        let (ri, rj) = (radii[c.i as usize], radii[c.j as usize]);
        let fn_ = law.kn * (ri * rj / (ri + rj) * c.overlap).sqrt() * c.overlap;
        assert!(
            (c.fn_ - fn_).abs() <= 1e-12 * fn_.max(1e-300),
            "{} vs {fn_}",
            c.fn_
        );
        net[c.i as usize] += c.force();
        net[c.j as usize] -= c.force();
    }
    let fmean = r.residuals.mean_normal_force;
    assert!(
        net.iter()
            .all(|f| f.length() <= 1e-8 * fmean * (1.0 + 1e-6))
    );
}
