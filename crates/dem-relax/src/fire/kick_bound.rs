//! A bound on the contact-point speeds a kick will give, known before the
//! kick: when it shows that the drift's step limit cannot bind, the kick
//! and the drift run in one pass, inside the force evaluation's packing
//! pass ([`dem_core::System::update_and_compute_forces`]), instead of a
//! kick pass of their own.
//!
//! The kick gives v′ = c₁ (v + Δt F/m) + c_v F and ω′ = c₁ (ω + Δt T/I) +
//! c_ω T (F/m and T/I in the last terms for mass-weighted mixing), with
//! c₁, c_v, c_ω ≥ 0. By the triangle inequality every disk's contact-point
//! speed |v′| + R |ω′| is at most
//!
//! c₁ s + c₁ Δt (F̂/m_min + R_max² τ̂/I_min) + c_v F̂ + c_ω R_max² τ̂,
//!
//! with s = max_i (|v_i| + R_i |ω_i|) the largest speed the last kick gave
//! (0 at rest), F̂ = max_i |F_i| and τ̂ = max_i |T_i|/R_i the maxima the
//! residuals already hold (so R_i |T_i| ≤ R_max² τ̂), and m_min, I_min,
//! R_max taken when the masses are. In a relaxation this is far below the
//! limit (contact points move ≲ 10⁻³ r̄ per iteration against `max_step` =
//! 0.1 r̄), so the fused pass is the rule and the separate one the
//! exception.

use dem_core::Real;
use serde::{Deserialize, Serialize};

use super::MixCoefficients;
use crate::criterion::Residuals;

/// What bounds the contact-point speeds of FIRE's next kick (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KickBound {
    /// max_i (|v_i| + R_i |ω_i|) after the last kick (0 at rest).
    pub speed: Real,
    /// The smallest of FIRE's masses m_i.
    pub mass_min: Real,
    /// The smallest of FIRE's moments of inertia I_i.
    pub inertia_min: Real,
    /// The largest radius R_i.
    pub radius_max: Real,
}

/// A bound that bounds nothing (infinite): every kick runs in its own pass.
impl Default for KickBound {
    fn default() -> KickBound {
        KickBound {
            speed: Real::INFINITY,
            mass_min: 0.0,
            inertia_min: 0.0,
            radius_max: Real::INFINITY,
        }
    }
}

impl KickBound {
    /// The bound for disks at rest with FIRE's masses `mass` and moments of
    /// inertia `inertia` and the largest radius `radius_max`.
    pub(super) fn at_rest(mass: &[Real], inertia: &[Real], radius_max: Real) -> KickBound {
        let mut bound = KickBound {
            speed: 0.0,
            mass_min: Real::INFINITY,
            inertia_min: Real::INFINITY,
            radius_max,
        };
        bound.retake_masses(mass, inertia);
        bound
    }

    /// Takes the smallest mass and moment of inertia again (the masses
    /// were retaken).
    pub(super) fn retake_masses(&mut self, mass: &[Real], inertia: &[Real]) {
        self.mass_min = mass.iter().copied().fold(Real::INFINITY, Real::min);
        self.inertia_min = inertia.iter().copied().fold(Real::INFINITY, Real::min);
    }

    /// The bound on every disk's |v′| + R |ω′| after a kick of `dt` with
    /// `mix`, from the forces whose maxima `residuals` holds; infinite when
    /// the residuals do not hold them (a state without a positive mean
    /// normal force keeps its maxima at 0).
    pub(super) fn speed_after(
        &self,
        dt: Real,
        mix: MixCoefficients,
        residuals: &Residuals,
        mass_weighted: bool,
    ) -> Real {
        // NaN counts as not positive.
        if residuals.mean_normal_force.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Real::INFINITY;
        }
        let force = residuals.max_force;
        // max_i R_i |T_i| ≤ R_max² max_i |T_i|/R_i.
        let torque_arm = self.radius_max * self.radius_max * residuals.max_torque;
        let (per_mass, per_inertia) = (force / self.mass_min, torque_arm / self.inertia_min);
        let c1 = mix.keep;
        if mass_weighted {
            c1 * self.speed
                + (c1 * dt + mix.force_gain) * per_mass
                + (c1 * dt + mix.torque_gain) * per_inertia
        } else {
            c1 * self.speed
                + c1 * dt * (per_mass + per_inertia)
                + mix.force_gain * force
                + mix.torque_gain * torque_arm
        }
    }
}

/// The choice between the fused and the separate kick, seen by the unit
/// tests (no-ops outside them): the tests force the separate kick and
/// record each separate kick's bound and speed.
pub(super) mod probe {
    use dem_core::Real;

    #[cfg(test)]
    thread_local! {
        /// Forces the separate kick on this thread.
        pub static SEPARATE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
        /// Fused kicks made on this thread.
        pub static FUSED: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
        /// (bound, speed, Δt) of every separate kick made on this thread.
        pub static SEEN: std::cell::RefCell<Vec<(Real, Real, Real)>> =
            const { std::cell::RefCell::new(Vec::new()) };
    }

    /// Whether a test forces the separate kick.
    #[inline(always)]
    pub fn separate_forced() -> bool {
        #[cfg(test)]
        return SEPARATE.get();
        #[cfg(not(test))]
        false
    }

    /// A fused kick was made.
    #[inline(always)]
    pub fn fused() {
        #[cfg(test)]
        FUSED.set(FUSED.get() + 1);
    }

    /// A separate kick of `_dt` with this bound gave this largest speed.
    #[inline(always)]
    pub fn separate(_bound: Real, _speed: Real, _dt: Real) {
        #[cfg(test)]
        SEEN.with_borrow_mut(|s| s.push((_bound, _speed, _dt)));
    }
}

#[cfg(test)]
mod tests {
    use super::probe::{FUSED, SEEN, SEPARATE};
    use crate::fire::{Fire, FireParams, Mixing};
    use crate::inertia::FireInertia;
    use dem_box::Cell;
    use dem_core::{ContactParams, Particles, System, Vector};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// `n` overlapping disks at random positions at packing fraction 0.86:
    /// the first kicks move contact points by more than `max_step`.
    fn random_system(n: usize, seed: u64) -> System {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let radii: Vec<f64> = (0..n).map(|_| rng.random_range(0.8..1.2)).collect();
        let area: f64 = radii.iter().map(|r| std::f64::consts::PI * r * r).sum();
        let l = (area / 0.86).sqrt();
        let pos = (0..n)
            .map(|_| Vector::new(rng.random::<f64>() * l, rng.random::<f64>() * l))
            .collect();
        let p = Particles::new(pos, radii).unwrap();
        System::new(Cell::square(l).unwrap(), p, ContactParams::default(), 0.3).unwrap()
    }

    /// Runs `iterations` FIRE iterations; returns the bits of the state and
    /// the fused and the separate kicks' counts.
    fn run(
        sys: &mut System,
        params: FireParams,
        iterations: usize,
        separate: bool,
    ) -> (Vec<u64>, usize, Vec<(f64, f64, f64)>) {
        SEPARATE.set(separate);
        FUSED.set(0);
        SEEN.with_borrow_mut(Vec::clear);
        let fire = Fire::new(params).unwrap();
        let mut state = fire.init(sys).unwrap();
        for _ in 0..iterations {
            fire.next_iter(sys, &mut state).unwrap();
        }
        let p = sys.particles();
        let mut bits: Vec<u64> = [p.positions(), p.velocities(), p.forces()]
            .iter()
            .flat_map(|v| v.iter().flat_map(|r| [r.x.to_bits(), r.y.to_bits()]))
            .collect();
        for a in [p.angles(), p.angular_velocities(), p.torques()] {
            bits.extend(a.iter().map(|x| x.to_bits()));
        }
        bits.extend(sys.history().iter().map(|h| h.xi.to_bits()));
        bits.push(state.dt.to_bits());
        bits.push(state.kick_bound.speed.to_bits());
        SEPARATE.set(false);
        (bits, FUSED.get(), SEEN.with_borrow(Vec::clone))
    }

    /// Fused against forced-separate kicks: the same bits, with both paths
    /// taken in the fused run (the first kicks hit the step limit).
    fn same_bits(n: usize, params: FireParams, iterations: usize, threads: usize) {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let base = random_system(n, 3);
            let (fused, n_fused, seen) = run(&mut base.clone(), params, iterations, false);
            let (separate, none, all) = run(&mut base.clone(), params, iterations, true);
            let what = format!(
                "{:?} {:?}, {threads} threads",
                params.mixing, params.inertia
            );
            assert!(
                n_fused > iterations / 2 && !seen.is_empty(),
                "{what}: {n_fused} fused, {} apart",
                seen.len()
            );
            assert_eq!((none, all.len()), (0, iterations), "{what}");
            assert!(fused == separate, "{what}");
        });
    }

    #[test]
    fn the_fused_kick_gives_the_separate_kicks_bits() {
        // 4 000 disks: above the threshold where the passes split.
        for threads in [1, 2] {
            same_bits(4000, FireParams::default(), 1500, threads);
        }
        let modes = [Mixing::Plain, Mixing::MassWeighted, Mixing::Separate]
            .into_iter()
            .flat_map(|m| [FireInertia::STIFFNESS, FireInertia::PHYSICAL].map(|i| (m, i)));
        for (mixing, inertia) in modes.skip(1) {
            let params = FireParams {
                mixing,
                inertia,
                ..FireParams::default()
            };
            same_bits(600, params, 800, 1);
        }
    }

    #[test]
    fn the_bound_holds_for_every_kick() {
        for mixing in [Mixing::Plain, Mixing::MassWeighted, Mixing::Separate] {
            for inertia in [FireInertia::STIFFNESS, FireInertia::PHYSICAL] {
                let params = FireParams {
                    mixing,
                    inertia,
                    ..FireParams::default()
                };
                let (_, _, seen) = run(&mut random_system(400, 7), params, 1200, true);
                for (k, &(bound, speed, _)) in seen.iter().enumerate() {
                    assert!(
                        speed <= bound,
                        "{mixing:?} {inertia:?} kick {k}: {speed} > {bound}"
                    );
                }
                // Tight enough to be useful: most kicks could have been fused.
                let fusable = seen
                    .iter()
                    .filter(|(b, _, dt)| b * dt <= 0.5 * params.max_step)
                    .count();
                assert!(
                    fusable > seen.len() / 2,
                    "{mixing:?} {inertia:?}: {fusable}"
                );
            }
        }
    }
}
