//! Two-disk analytic cases of the Hertz–Mindlin law: force against overlap,
//! Mindlin's tangential stiffness, stick → slip at μ f_n, unloading at a
//! stuck spring, the energy whose derivative is the force, and the duration
//! of an elastic Hertzian collision.

use dem_box::Cell;
use dem_core::{ContactLaw, ContactParams, Dashpots, DynamicsParams, Particles, System, Vector};

const L: f64 = 40.0;

/// k_n = 1 (E = 3/2, ν = 0), k_t/k_n = 3/2, μ = 1/2, no dashpots.
fn law() -> ContactParams {
    let p = ContactParams::hertz_mindlin(1.5, 0.0, 0.5).unwrap();
    assert_eq!(
        (p.law, p.kn, p.kt_ratio),
        (ContactLaw::HertzMindlin, 1.0, 1.5)
    );
    p
}

fn pair(r1: f64, r2: f64, sep: Vector, params: ContactParams) -> System {
    let c = Vector::splat(L / 2.0);
    let p = Particles::new(vec![c + sep, c], vec![r1, r2]).unwrap();
    System::new(Cell::square(L).unwrap(), p, params, 0.3).unwrap()
}

/// f_n = k_n √(R* δ) δ.
fn hertz(kn: f64, r1: f64, r2: f64, delta: f64) -> f64 {
    kn * (r1 * r2 / (r1 + r2) * delta).sqrt() * delta
}

#[test]
fn normal_force_is_hertz_and_grows_as_the_overlap_to_three_halves() {
    let p = ContactParams { kn: 2.5, ..law() };
    let (r1, r2) = (1.1, 0.85);
    let mut last: Option<(f64, f64)> = None;
    for delta in [1e-4, 1e-3, 1e-2, 5e-2] {
        // Along a diagonal, so both components are tested.
        let sep = (r1 + r2 - delta) * Vector::from_angle(0.7);
        let mut s = pair(r1, r2, sep, p);
        s.compute_forces(Dashpots::Off).unwrap();
        let f = s.particles().forces()[0];
        // The overlap the disks have (their coordinates are rounded).
        let x = s.particles().positions();
        let actual = r1 + r2 - (x[0] - x[1]).length();
        let expected = hertz(2.5, r1, r2, actual);
        let rel = (f.length() - expected).abs() / expected;
        assert!(
            rel < 1e-13,
            "δ = {delta}: |F| = {} vs {expected}",
            f.length()
        );
        assert!(f.normalize().dot(Vector::from_angle(0.7)) > 1.0 - 1e-15);
        assert_eq!(s.particles().torques(), &[0.0, 0.0]);
        if let Some((d0, f0)) = last {
            let slope = (f.length() / f0).ln() / (delta / d0).ln();
            assert!((slope - 1.5).abs() < 1e-9, "slope {slope}");
        }
        last = Some((delta, f.length()));
    }
}

/// Moves disk 0 along +y (n = +x, t = +y) by `total` in `steps` evaluations;
/// returns the contact after each.
fn slide(s: &mut System, total: f64, steps: usize) -> Vec<dem_core::observables::ContactRecord> {
    (0..steps)
        .map(|_| {
            s.particles_mut().positions_mut()[0].y += total / steps as f64;
            s.compute_forces(Dashpots::Off).unwrap();
            s.contacts()[0]
        })
        .collect()
}

#[test]
fn tangential_stiffness_is_mindlins_kt_times_the_contact_radius() {
    let (r1, r2, delta) = (1.0, 0.8, 0.02);
    let mut s = pair(r1, r2, Vector::new(r1 + r2 - delta, 0.0), law());
    s.compute_forces(Dashpots::Off).unwrap();
    let y0 = s.particles().positions()[0].y;
    let c = slide(&mut s, 1e-5, 1)[0];
    // The displacement the disk made (its coordinate is rounded); the arc
    // ξ differs from it by O(u²/d²).
    let u = s.particles().positions()[0].y - y0;
    // The overlap grew by O(u²); the contact radius is that of δ.
    let a = (r1 * r2 / (r1 + r2) * c.overlap).sqrt();
    // Finite-difference stiffness −∂f_t/∂u against k_t a (ξ = u to O(u²)).
    let stiffness = -c.ft / u;
    let rel = (stiffness - 1.5 * a).abs() / (1.5 * a);
    assert!(rel < 1e-10, "−∂f_t/∂u = {stiffness} vs k_t a = {}", 1.5 * a);
    // And f_t = −k_t a ξ exactly in terms of the stored spring.
    assert!((c.ft + 1.5 * a * c.xi).abs() < 1e-16);
    assert!(!c.sliding);
}

#[test]
fn tangential_force_sticks_then_slides_at_mu_fn_with_the_spring_reset() {
    let (r1, r2, delta) = (1.0, 1.0, 0.02);
    let mut s = pair(r1, r2, Vector::new(r1 + r2 - delta, 0.0), law());
    s.compute_forces(Dashpots::Off).unwrap();
    let fn0 = hertz(1.0, r1, r2, delta);
    let a = (0.5 * delta).sqrt();
    // Sticking until k_t a ξ reaches μ f_n: ξ* = μ f_n/(k_t a) = μ δ/k_t_ratio.
    let xi_star = 0.5 * fn0 / (1.5 * a);
    let hist = slide(&mut s, 2.0 * xi_star, 200);
    let first_slide = hist.iter().position(|c| c.sliding).expect("must slide");
    let before = &hist[first_slide - 1];
    assert!(!before.sliding && before.ft.abs() < 0.5 * before.fn_);
    // The contact slid where the displacement passed ξ* (to one step).
    let at = (first_slide + 1) as f64 * 2.0 * xi_star / 200.0;
    assert!(
        (at - xi_star).abs() <= 2.0 * xi_star / 200.0 + 1e-3 * xi_star,
        "slid at {at}, ξ* = {xi_star}"
    );
    let c = hist.last().unwrap();
    assert!(c.sliding && c.ft < 0.0);
    assert!((c.ft.abs() - 0.5 * c.fn_).abs() < 1e-15 * c.fn_);
    // The spring is reset to the capped length: k_t a |ξ| = μ f_n.
    let a_now = (0.5 * c.overlap).sqrt();
    assert!((1.5 * a_now * c.xi.abs() - 0.5 * c.fn_).abs() < 1e-15);
}

#[test]
fn unloading_at_a_stuck_spring_scales_the_tangential_force_with_the_contact_radius() {
    let (r1, r2) = (1.0, 1.0);
    let mut s = pair(r1, r2, Vector::new(1.96, 0.0), law());
    s.compute_forces(Dashpots::Off).unwrap();
    let c0 = *slide(&mut s, 1e-3, 10).last().unwrap();
    assert!(!c0.sliding);
    // Pull disk 0 out along the normal: δ 0.04 → 0.03 (the normal turns by
    // O(1e-3 · 1e-2), the spring changes by the arc d Δφ, tiny).
    let n = c0.normal();
    s.particles_mut().positions_mut()[0] += 0.01 * n;
    s.compute_forces(Dashpots::Off).unwrap();
    let c1 = s.contacts()[0];
    let (a0, a1) = ((0.5 * c0.overlap).sqrt(), (0.5 * c1.overlap).sqrt());
    assert!(!c1.sliding);
    assert!(
        (c1.xi - c0.xi).abs() < 1e-6 * c0.xi.abs(),
        "ξ {} → {}",
        c0.xi,
        c1.xi
    );
    let rel = (c1.ft / c0.ft - (a1 / a0) * (c1.xi / c0.xi)).abs();
    assert!(
        rel < 1e-12,
        "f_t ratio {} vs a ratio {}",
        c1.ft / c0.ft,
        a1 / a0
    );
}

#[test]
fn the_elastic_energy_is_the_work_of_the_forces() {
    let (r1, r2) = (1.2, 0.9);
    let energy_at = |delta: f64| {
        let mut s = pair(r1, r2, Vector::new(r1 + r2 - delta, 0.0), law());
        s.compute_forces(Dashpots::Off).unwrap();
        s.elastic_energy()
    };
    for delta in [3e-3, 1e-2, 4e-2] {
        let h = 1e-6 * delta;
        let de = (energy_at(delta + h) - energy_at(delta - h)) / (2.0 * h);
        let f = hertz(1.0, r1, r2, delta);
        assert!(
            (de - f).abs() < 1e-7 * f,
            "δ = {delta}: dE/dδ = {de}, f_n = {f}"
        );
    }
    // The tangential part: ∂E/∂ξ = k_t a ξ = −f_t at a stuck contact.
    let mut s = pair(r1, r2, Vector::new(r1 + r2 - 0.03, 0.0), law());
    s.compute_forces(Dashpots::Off).unwrap();
    let c = *slide(&mut s, 2e-3, 20).last().unwrap();
    let reduced = r1 * r2 / (r1 + r2);
    let p = law();
    let h = 1e-6 * c.xi.abs();
    let de = (p.elastic_energy(c.overlap, reduced, c.xi + h)
        - p.elastic_energy(c.overlap, reduced, c.xi - h))
        / (2.0 * h);
    assert!(
        (de + c.ft).abs() < 1e-7 * c.ft.abs(),
        "∂E/∂ξ = {de}, f_t = {}",
        c.ft
    );
}

/// ∫₀¹ dx/√(1 − x^{5/2}) by the substitution x = 1 − t² (no endpoint
/// singularity) and composite Simpson: the Hertzian collision integral.
fn collision_integral() -> f64 {
    let f = |t: f64| {
        let x: f64 = 1.0 - t * t;
        if t == 0.0 {
            // lim 2t/√(1 − x^{5/2}) = 2/√(5/2).
            return 2.0 / 2.5f64.sqrt();
        }
        2.0 * t / (1.0 - x.powf(2.5)).sqrt()
    };
    let n = 20_000;
    let h = 1.0 / n as f64;
    let mut sum = f(0.0) + f(1.0);
    for k in 1..n {
        sum += f(k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
    }
    let integral = sum * h / 3.0;
    // √π Γ(7/5)/Γ(9/10) = 1.47164…
    assert!((integral - 1.47164).abs() < 1e-5, "{integral}");
    integral
}

#[test]
fn an_elastic_collision_lasts_the_hertzian_time_and_conserves_energy() {
    // m δ̈ = −K δ^{3/2} (K = k_n √R*, m the effective mass): the disks touch
    // for t_c = 2 (δ_max/v₀) ∫₀¹ dx/√(1 − x^{5/2}), with
    // (2/5) K δ_max^{5/2} = ½ m v₀² (v₀ the approach speed).
    let p = ContactParams { mu: 0.0, ..law() };
    let (r, v0) = (1.0, 0.02);
    let mut s = pair(r, r, Vector::new(2.0 + 1e-9, 0.0), p);
    s.particles_mut().velocities_mut()[0] = Vector::new(-v0 / 2.0, 0.0);
    s.particles_mut().velocities_mut()[1] = Vector::new(v0 / 2.0, 0.0);
    s.compute_forces(Dashpots::On).unwrap();
    let meff = std::f64::consts::PI / 2.0;
    let k = (0.5f64).sqrt();
    let delta_max = (1.25 * meff * v0 * v0 / k).powf(0.4);
    let tc = 2.0 * delta_max / v0 * collision_integral();
    let dt = tc / 4000.0;
    let dp = DynamicsParams {
        dt,
        drag: 0.0,
        dashpots: Dashpots::On,
    };
    let (mut t, mut touching, mut start, mut end, mut max_overlap) =
        (0.0f64, false, 0.0f64, 0.0f64, 0.0f64);
    for _ in 0..20_000 {
        s.run_dynamics(&dp, 1).unwrap();
        t += dt;
        let c = s.contacts();
        match (touching, c.first()) {
            (false, Some(_)) => (touching, start) = (true, t),
            (true, None) => {
                end = t;
                break;
            }
            _ => {}
        }
        if let Some(c) = c.first() {
            max_overlap = max_overlap.max(c.overlap);
        }
    }
    assert!(end > 0.0, "the disks must separate");
    let duration = end - start;
    assert!(
        (duration - tc).abs() < 2e-3 * tc,
        "contact lasted {duration}, Hertz predicts {tc}"
    );
    assert!((max_overlap - delta_max).abs() < 1e-3 * delta_max);
    let v = s.particles().velocities();
    // Disk 0 (at +x) comes back along +x.
    let rebound = v[0].x - v[1].x;
    assert!(
        (rebound - v0).abs() < 1e-4 * v0,
        "rebound {rebound} vs {v0}"
    );
}
