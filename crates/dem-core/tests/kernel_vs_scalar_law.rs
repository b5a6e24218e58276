//! The force kernel (four contacts per SIMD step, the rest one by one)
//! updates every contact exactly as the public scalar contact law does:
//! after an evaluation, every pair's spring ξ and stored normal equal, bit
//! for bit, what `ContactGeometry::new`, `spring_increment`,
//! `contact_velocities` and `contact_force` give from the state before it,
//! with dashpots on and off, for small turns (arcsine series) and for large
//! ones (atan2), for the linear and the Hertz–Mindlin law; and the forces and torques on every disk, and the totals,
//! equal the scalar law's summed over the pairs (to rounding: the kernel
//! sums in its own order).

mod common;

use dem_core::{
    ContactGeometry, ContactLaw, ContactParams, Dashpots, RollingResistance, System, Vector,
    contact_force, contact_velocities, effective_mass, rolling_increment, rolling_torque,
    spring_increment,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What the scalar law gives for the next evaluation.
struct Expected {
    /// (ξ, normal, ξ_r) of every pair, as bits.
    pairs: Vec<(u64, [u64; 2], u64)>,
    /// Force and torque on every disk, summed over its contacts.
    force: Vec<Vector>,
    torque: Vec<f64>,
    /// Σ |F| and Σ |T| over every disk's contacts (the scale of rounding).
    force_scale: Vec<f64>,
    torque_scale: Vec<f64>,
    contacts: usize,
    /// Contacts at the Coulomb cap.
    sliding: usize,
    normal_force_sum: f64,
}

/// The scalar law's results for the next evaluation.
fn scalar_expectation(sys: &System, angles_before: &[f64], dashpots: Dashpots) -> Expected {
    let p = sys.particles();
    let params = match dashpots {
        Dashpots::On => *sys.params(),
        Dashpots::Off => sys.params().without_damping(),
    };
    let (pos, vel, w, th, rad, mass) = (
        p.positions(),
        p.velocities(),
        p.angular_velocities(),
        p.angles(),
        p.radii(),
        p.mass(),
    );
    let n = pos.len();
    let mut e = Expected {
        pairs: Vec::new(),
        force: vec![Vector::ZERO; n],
        torque: vec![0.0; n],
        force_scale: vec![0.0; n],
        torque_scale: vec![0.0; n],
        contacts: 0,
        sliding: 0,
        normal_force_sum: 0.0,
    };
    e.pairs = sys
        .neighbors()
        .pairs()
        .map(|s| {
            let (i, j) = (s.i as usize, s.j as usize);
            let r = pos[i] - pos[j] - s.offset;
            match ContactGeometry::new(r, rad[i], rad[j]) {
                None => (
                    0.0f64.to_bits(),
                    [s.n_prev.x.to_bits(), s.n_prev.y.to_bits()],
                    0.0f64.to_bits(),
                ),
                Some(g) => {
                    let (dthi, dthj) = (th[i] - angles_before[i], th[j] - angles_before[j]);
                    let inc = spring_increment(&g, s.n_prev, dthi, dthj);
                    let mut xi = if s.touching { s.xi + inc } else { 0.0 };
                    let (vn, vt, meff) = match dashpots {
                        Dashpots::On => {
                            let (vn, vt) = contact_velocities(&g, vel[i] - vel[j], w[i], w[j]);
                            (vn, vt, effective_mass(mass[i], mass[j]))
                        }
                        Dashpots::Off => (0.0, 0.0, 0.0),
                    };
                    let c = contact_force(&params, &g, vn, vt, meff, &mut xi);
                    let f = c.vector(&g);
                    let mut xi_r = if s.touching && params.rolling.is_some() {
                        s.xi_roll + rolling_increment(&g, dthi, dthj)
                    } else {
                        0.0
                    };
                    let m = rolling_torque(&params, &g, c.fn_, &mut xi_r);
                    let (ti, tj) = (-g.lever_i * c.ft + m, -g.lever_j * c.ft - m);
                    e.force[i] += f;
                    e.force[j] -= f;
                    e.torque[i] += ti;
                    e.torque[j] += tj;
                    e.force_scale[i] += f.length();
                    e.force_scale[j] += f.length();
                    e.torque_scale[i] += ti.abs();
                    e.torque_scale[j] += tj.abs();
                    e.contacts += 1;
                    e.sliding += usize::from(c.sliding);
                    e.normal_force_sum += c.fn_;
                    (
                        xi.to_bits(),
                        [g.normal.x.to_bits(), g.normal.y.to_bits()],
                        xi_r.to_bits(),
                    )
                }
            }
        })
        .collect();
    e
}

#[test]
fn kernel_updates_every_contact_like_the_scalar_law() {
    kernel_matches_scalar_law(ContactParams::default());
}

#[test]
fn kernel_updates_every_contact_like_the_scalar_hertz_mindlin_law() {
    let law = ContactParams {
        gamma_n: 0.5,
        gamma_t: 0.25,
        ..ContactParams::hertz_mindlin(1.0, 0.3, 0.5).unwrap()
    };
    assert_eq!(law.law, ContactLaw::HertzMindlin);
    kernel_matches_scalar_law(law);
}

#[test]
fn kernel_updates_every_contact_like_the_scalar_law_with_rolling_resistance() {
    let rolling = Some(RollingResistance {
        kr_ratio: 0.25,
        mu_r: 0.05,
    });
    for law in [
        ContactParams::default(),
        ContactParams::hertz_mindlin(1.0, 0.3, 0.5).unwrap(),
    ] {
        kernel_matches_scalar_law(ContactParams { rolling, ..law });
    }
}

fn kernel_matches_scalar_law(law: ContactParams) {
    let cell = common::square_for(3000, 0.9);
    let mut sys = common::random_system(cell, 3000, 17, law);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    {
        let v = sys.particles_mut().view_mut();
        for i in 0..v.vel.len() {
            v.vel[i] = Vector::new(rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1));
            v.omega[i] = rng.random_range(-0.1..0.1);
        }
    }
    sys.compute_forces(Dashpots::On).unwrap();
    let (mut large_turns, mut sliding) = (0, 0);
    for (round, amplitude) in [1e-3, 3e-3, 2e-2, 1e-3, 5e-2, 1e-4].into_iter().enumerate() {
        let dashpots = if round % 2 == 0 {
            Dashpots::On
        } else {
            Dashpots::Off
        };
        let before_angles = sys.particles().angles().to_vec();
        let before_normals: Vec<Vector> = sys.neighbors().pairs().map(|s| s.n_prev).collect();
        common::jiggle(&mut sys, amplitude, &mut rng);
        // Rebuilds keep the pair order only if none happens: stay below the skin.
        assert!(!sys.neighbors().needs_rebuild(sys.cell(), sys.particles()));
        let expected = scalar_expectation(&sys, &before_angles, dashpots);
        sliding += expected.sliding;
        let totals = sys.compute_forces(dashpots).unwrap();
        assert_eq!(
            totals.contacts, expected.contacts,
            "round {round}: contacts"
        );
        let rel =
            (totals.normal_force_sum - expected.normal_force_sum).abs() / expected.normal_force_sum;
        assert!(rel < 1e-12, "round {round}: Σ f_n off by {rel:e}");
        let p = sys.particles();
        for i in 0..p.len() {
            let df = (p.forces()[i] - expected.force[i]).length();
            let dt = (p.torques()[i] - expected.torque[i]).abs();
            assert!(
                df <= 1e-12 * expected.force_scale[i],
                "round {round}, disk {i}: force {} vs {}",
                p.forces()[i],
                expected.force[i]
            );
            assert!(
                dt <= 1e-12 * expected.torque_scale[i],
                "round {round}, disk {i}: torque {} vs {}",
                p.torques()[i],
                expected.torque[i]
            );
        }
        let pairs: Vec<_> = sys.neighbors().pairs().collect();
        let mut touching = 0;
        for (k, (s, e)) in pairs.iter().zip(&expected.pairs).enumerate() {
            assert_eq!(
                s.xi.to_bits(),
                e.0,
                "round {round}, pair {k}: ξ {} vs {}",
                s.xi,
                f64::from_bits(e.0)
            );
            assert_eq!(
                s.xi_roll.to_bits(),
                e.2,
                "round {round}, pair {k}: ξ_r {} vs {}",
                s.xi_roll,
                f64::from_bits(e.2)
            );
            if s.touching {
                touching += 1;
                assert_eq!(
                    [s.n_prev.x.to_bits(), s.n_prev.y.to_bits()],
                    e.1,
                    "round {round}, pair {k}: normal"
                );
                if (s.n_prev - before_normals[k]).length() > 1e-2
                    && before_normals[k] != Vector::ZERO
                {
                    large_turns += 1;
                }
            }
        }
        assert!(touching > 3000, "round {round}: only {touching} contacts");
    }
    assert!(
        large_turns > 10,
        "the atan2 path must be exercised ({large_turns} large turns)"
    );
    assert!(
        sliding > 100,
        "the Coulomb cap must be exercised ({sliding} slides)"
    );
}
