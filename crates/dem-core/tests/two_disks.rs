//! Two-disk analytic cases of the contact law.

use dem_box::Cell;
use dem_core::{ContactParams, Dashpots, DynamicsParams, Particles, System, Vector};

const L: f64 = 40.0;

fn pair(r1: f64, r2: f64, sep: Vector, params: ContactParams) -> System {
    let c = Vector::splat(L / 2.0);
    let p = Particles::new(vec![c + sep, c], vec![r1, r2]).unwrap();
    System::new(Cell::square(L).unwrap(), p, params, 0.3).unwrap()
}

fn frictional() -> ContactParams {
    ContactParams::default().without_damping()
}

#[test]
fn head_on_normal_force_is_kn_delta() {
    let params = ContactParams {
        kn: 2.0,
        ..frictional()
    };
    let mut s = pair(1.0, 0.8, Vector::new(1.7, 0.0), params);
    s.compute_forces(Dashpots::Off).unwrap();
    let f = s.particles().forces();
    assert!((f[0] - Vector::new(2.0 * 0.1, 0.0)).length() < 1e-13);
    assert!((f[1] + f[0]).length() == 0.0);
    assert_eq!(s.particles().torques(), &[0.0, 0.0]);
}

#[test]
fn normal_dashpot_force() {
    let params = ContactParams {
        gamma_n: 0.7,
        ..frictional()
    };
    let mut s = pair(1.0, 1.0, Vector::new(1.9, 0.0), params);
    s.particles_mut().velocities_mut()[0] = Vector::new(-0.3, 0.0); // approaching
    s.compute_forces(Dashpots::On).unwrap();
    let m = std::f64::consts::PI;
    let meff = m / 2.0;
    let expected = 0.1 + 0.7 * meff * 0.3;
    assert!((s.particles().forces()[0].x - expected).abs() < 1e-13);
}

/// Moves disk 0 tangentially (along +y, with n = +x, t = +y) in small steps.
fn slide_tangentially(s: &mut System, total: f64, steps: usize) -> Vec<(f64, f64, bool)> {
    let mut out = Vec::new();
    for _ in 0..steps {
        s.particles_mut().positions_mut()[0].y += total / steps as f64;
        s.compute_forces(Dashpots::Off).unwrap();
        let c = s.contacts()[0];
        out.push((c.xi, c.ft, c.sliding));
    }
    out
}

#[test]
fn tangential_stick_then_slip_at_mu_fn() {
    let mut s = pair(1.0, 1.0, Vector::new(1.9, 0.0), frictional());
    s.compute_forces(Dashpots::Off).unwrap();
    // Small move: stick, f_t = −k_t ξ with ξ ≈ tangential displacement.
    let hist = slide_tangentially(&mut s, 0.02, 20);
    let (xi, ft, sliding) = *hist.last().unwrap();
    let c = s.contacts()[0];
    // ξ equals the accumulated contact-point displacement t·Δr (to O(Δ²) of the rotating frame).
    assert!((xi - 0.02).abs() < 2e-4, "xi = {xi}");
    assert!((ft + 0.5 * xi).abs() < 1e-15);
    assert!(!sliding);
    // Large move: the force saturates at exactly μ f_n.
    slide_tangentially(&mut s, 0.5, 50);
    let c2 = s.contacts()[0];
    assert!(c2.sliding);
    assert!((c2.ft.abs() - 0.5 * c2.fn_).abs() < 1e-14 * c2.fn_.max(1.0));
    assert!(c2.ft < 0.0 && c.ft < 0.0);
    // The spring is reset to the capped length: k_t |ξ| = μ f_n.
    assert!((0.5 * c2.xi.abs() - 0.5 * c2.fn_).abs() < 1e-14);
}

#[test]
fn rolling_without_slip_keeps_spring_zero() {
    // Disk 0 rolls over a fixed disk 1: the contact point moves with both.
    let (r0, r1) = (1.0, 1.2);
    let mut s = pair(r0, r1, Vector::new(2.15, 0.0), frictional());
    s.compute_forces(Dashpots::Off).unwrap();
    let d = 2.15f64;
    let delta = r0 + r1 - d;
    let (rho0, rho1) = (r0 - delta / 2.0, r1 - delta / 2.0);
    let c = Vector::splat(L / 2.0);
    let steps = 200;
    let dphi = 0.3 / steps as f64;
    let mut phi = 0.0f64;
    for _ in 0..steps {
        phi += dphi;
        let p = s.particles_mut();
        p.positions_mut()[0] = c + d * Vector::new(phi.cos(), phi.sin());
        // Rolling on a fixed disk: θ = φ (d/ρ₀) with ρ₀ + ρ₁ = d… contact-point
        // condition ρ₀ Δθ₀ = d Δφ − ρ₀ Δφ ⇒ Δθ₀ = Δφ (d − ρ₀)/ρ₀ + Δφ.
        p.angles_mut()[0] = phi * (1.0 + rho1 / rho0);
        s.compute_forces(Dashpots::Off).unwrap();
    }
    let xi = s.contacts()[0].xi;
    assert!(xi.abs() < 1e-12, "xi = {xi}");
}

#[test]
fn rigid_rotation_keeps_spring() {
    let mut s = pair(1.0, 0.9, Vector::new(1.8, 0.0), frictional());
    s.compute_forces(Dashpots::Off).unwrap();
    // Load the spring a little first.
    slide_tangentially(&mut s, 0.01, 5);
    let xi0 = s.contacts()[0].xi;
    let fn0 = s.contacts()[0].fn_;
    let c = Vector::splat(L / 2.0);
    let r0 = s.particles().positions()[0] - c;
    let th0 = s.particles().angles().to_vec();
    let steps = 100;
    for k in 1..=steps {
        let a = 1.2 * k as f64 / steps as f64;
        let rot = Vector::from_angle(a);
        let p = s.particles_mut();
        p.positions_mut()[0] = c + rot.rotate(r0);
        p.angles_mut()[0] = th0[0] + a;
        p.angles_mut()[1] = th0[1] + a;
        s.compute_forces(Dashpots::Off).unwrap();
    }
    let cont = s.contacts()[0];
    assert!((cont.xi - xi0).abs() < 1e-12, "xi {} vs {}", cont.xi, xi0);
    assert!((cont.fn_ - fn0).abs() < 1e-12);
}

#[test]
fn torques_follow_from_the_tangential_force() {
    let mut s = pair(1.0, 0.7, Vector::new(1.6, 0.0), frictional());
    s.compute_forces(Dashpots::Off).unwrap();
    s.particles_mut().angles_mut()[0] += 0.01; // spin disk 0 counter-clockwise
    s.compute_forces(Dashpots::Off).unwrap();
    let c = s.contacts()[0];
    let delta = 1.7 - 1.6;
    let (rho0, rho1) = (1.0 - delta / 2.0, 0.7 - delta / 2.0);
    // ω₀ > 0 ⇒ ξ = −ρ₀ Δθ < 0, f_t > 0, torque on 0 opposes the spin.
    assert!((c.xi + rho0 * 0.01).abs() < 1e-15);
    let t = s.particles().torques();
    assert!((t[0] + rho0 * c.ft).abs() < 1e-16 && t[0] < 0.0);
    assert!((t[1] + rho1 * c.ft).abs() < 1e-16);
    // Force on 0 is f_t along t = +y.
    assert!((s.particles().forces()[0].y - c.ft).abs() < 1e-16);
}

#[test]
fn damped_collision_restitution_matches_prediction() {
    let gamma_n = 0.4;
    let params = ContactParams {
        gamma_n,
        mu: 0.0,
        ..ContactParams::default()
    };
    let mut s = pair(1.0, 1.0, Vector::new(2.05, 0.0), params);
    let v0 = 0.05;
    s.particles_mut().velocities_mut()[0] = Vector::new(-v0, 0.0);
    s.particles_mut().velocities_mut()[1] = Vector::new(v0, 0.0);
    s.compute_forces(Dashpots::On).unwrap();
    let dp = DynamicsParams {
        dt: 0.002,
        drag: 0.0,
        dashpots: Dashpots::On,
    };
    s.run_dynamics(&dp, 20_000).unwrap();
    let v = s.particles().velocities();
    let e = (v[0].x - v[1].x) / (2.0 * v0);
    let meff = std::f64::consts::PI / 2.0;
    let eta = gamma_n / 2.0;
    let tc = std::f64::consts::PI / (1.0 / meff - eta * eta).sqrt();
    let predicted = (-eta * tc).exp();
    assert!(
        (e - predicted).abs() < 2e-3,
        "e = {e}, predicted {predicted}"
    );
}
