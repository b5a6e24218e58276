//! FIRE's work on the disks besides the force evaluation: the kick with
//! mixing (run inside the evaluation's packing pass, or in a pass of its
//! own when the drift's step limit may bind: [`super::KickBound`]), and the
//! measurement of the residuals and of the next iteration's sums.
//!
//! Their cost is in the divisions and square roots (three divisions and a
//! root per disk in the kick, one division in the measurement), so these
//! run four disks at a time in SIMD lanes (`wide::f64x4`). Each lane
//! performs the scalar formula's IEEE operations in its order, maxima are
//! exact in any order, and the sums are still taken disk by disk in index
//! order, so both passes give the scalar formulas' bits (the tests below
//! compare them) and FIRE's path is the same on any CPU and pool.

use dem_core::reduce::fixed_order_chunks;
use dem_core::{ForceTotals, Real, System, Vector};
use wide::f64x4;

use super::{FireSums, MixCoefficients};
use crate::criterion::Residuals;

/// Lanes `a[i..i + 4]`.
#[inline(always)]
fn lanes(a: &[Real], i: usize) -> f64x4 {
    f64x4::new([a[i], a[i + 1], a[i + 2], a[i + 3]])
}

/// The x and the y components of `a[i..i + 4]`, as lanes.
#[inline(always)]
fn components(a: &[Vector], i: usize) -> (f64x4, f64x4) {
    (
        f64x4::new([a[i].x, a[i + 1].x, a[i + 2].x, a[i + 3].x]),
        f64x4::new([a[i].y, a[i + 1].y, a[i + 2].y, a[i + 3].y]),
    )
}

/// What the kick of one FIRE step reads: the forces and torques, the
/// radii, FIRE's masses and moments of inertia, Δt and the mixing.
pub(super) struct Kick<'a> {
    pub force: &'a [Vector],
    pub torque: &'a [Real],
    pub radius: &'a [Real],
    pub mass: &'a [Real],
    pub inertia: &'a [Real],
    pub dt: Real,
    pub mix: MixCoefficients,
    /// Mixing with F/m and T/I instead of F and T ([`super::Mixing::MassWeighted`]).
    pub mass_weighted: bool,
}

impl Kick<'_> {
    /// Disk `i` with velocity `v` and angular velocity `w`: v′ = c₁ (v + Δt
    /// F/m) + c_v F (or c_v F/m), ω′ likewise; returns (v′, ω′) and the
    /// contact-point speed |v′| + R |ω′|. The reference the lanes follow.
    #[inline(always)]
    fn disk(&self, i: usize, v: Vector, w: Real) -> (Vector, Real, Real) {
        let (f, t, m, inr) = (self.force[i], self.torque[i], self.mass[i], self.inertia[i]);
        let MixCoefficients {
            keep: c1,
            force_gain: cv,
            torque_gain: cw,
        } = self.mix;
        let vn = v + self.dt * f / m;
        let wn = w + self.dt * t / inr;
        let (vn, wn) = if self.mass_weighted {
            (c1 * vn + cv * f / m, c1 * wn + cw * t / inr)
        } else {
            (c1 * vn + cv * f, c1 * wn + cw * t)
        };
        (vn, wn, vn.length() + self.radius[i] * wn.abs())
    }

    /// Kicks disks `base..base + vel.len()` (their velocities `vel` and
    /// angular velocities `omega`) and returns their largest contact-point
    /// speed (0 for none).
    pub(super) fn chunk(&self, base: usize, vel: &mut [Vector], omega: &mut [Real]) -> Real {
        let quads = vel.len() / 4 * 4;
        let (dt, c1) = (f64x4::splat(self.dt), f64x4::splat(self.mix.keep));
        let (cv, cw) = (
            f64x4::splat(self.mix.force_gain),
            f64x4::splat(self.mix.torque_gain),
        );
        let mut vmax = f64x4::ZERO;
        for k in (0..quads).step_by(4) {
            let i = base + k;
            let (fx, fy) = components(self.force, i);
            let (vx, vy) = components(vel, k);
            let (t, w) = (lanes(self.torque, i), lanes(omega, k));
            let (m, inr) = (lanes(self.mass, i), lanes(self.inertia, i));
            let (mut vnx, mut vny) = (vx + dt * fx / m, vy + dt * fy / m);
            let mut wn = w + dt * t / inr;
            if self.mass_weighted {
                (vnx, vny) = (c1 * vnx + cv * fx / m, c1 * vny + cv * fy / m);
                wn = c1 * wn + cw * t / inr;
            } else {
                (vnx, vny) = (c1 * vnx + cv * fx, c1 * vny + cv * fy);
                wn = c1 * wn + cw * t;
            }
            let speed = (vnx * vnx + vny * vny).sqrt() + lanes(self.radius, i) * wn.abs();
            vmax = vmax.max(speed);
            let (x, y, w) = (vnx.to_array(), vny.to_array(), wn.to_array());
            for l in 0..4 {
                vel[k + l] = Vector::new(x[l], y[l]);
                omega[k + l] = w[l];
            }
        }
        let mut vmax = vmax.to_array().into_iter().fold(0.0, Real::max);
        for k in quads..vel.len() {
            let (v, w, speed) = self.disk(base + k, vel[k], omega[k]);
            (vel[k], omega[k]) = (v, w);
            vmax = vmax.max(speed);
        }
        vmax
    }
}

/// The residuals of the forces just evaluated on `sys` (with the totals
/// the evaluation returned) and FIRE's sums for the next iteration with
/// masses `m` and moments of inertia `inr`, in one pass over the disks.
/// The sums in the mass metric are taken only if `mass_weighted` (they
/// cost two divisions per disk) and are 0 otherwise.
pub(super) fn measure(
    sys: &System,
    totals: &ForceTotals,
    m: &[Real],
    inr: &[Real],
    mass_weighted: bool,
) -> (Residuals, FireSums) {
    let q = sys.particles();
    let (f, t, v, w, r) = (
        q.forces(),
        q.torques(),
        q.velocities(),
        q.angular_velocities(),
        q.radii(),
    );
    let (sums, maxima) = fixed_order_chunks(q.len(), |range| {
        // The same range of every array, so the loop needs no bounds checks;
        // the sums in locals, which stay in registers.
        let (f, t, v, w) = (
            &f[range.clone()],
            &t[range.clone()],
            &v[range.clone()],
            &w[range.clone()],
        );
        let (m, inr) = (&m[range.clone()], &inr[range.clone()]);
        let [mut s0, mut s1, mut s2, mut s3, mut s4, mut s5, mut s6] = [0.0; FireSums::COUNT];
        let mut max_f2: Real = 0.0;
        for i in 0..f.len() {
            // a2 = |F_i|², the residual's term too.
            let [a0, a1, a2, a3, a4, a5, a6] =
                FireSums::terms(f[i], t[i], v[i], w[i], m[i], inr[i], mass_weighted);
            (s0, s1, s2, s3, s4) = (s0 + a0, s1 + a1, s2 + a2, s3 + a3, s4 + a4);
            (s5, s6) = (s5 + a5, s6 + a6);
            max_f2 = max_f2.max(a2);
        }
        (
            [s0, s1, s2, s3, s4, s5, s6],
            [max_f2, max_torque_per_radius(t, &r[range])],
        )
    });
    (
        Residuals::from_squared_maxima(totals, maxima),
        FireSums::from_totals(sums),
    )
}

/// max_i |t_i|/r_i (0 for none), four disks at a time.
fn max_torque_per_radius(t: &[Real], r: &[Real]) -> Real {
    let quads = t.len().min(r.len()) / 4 * 4;
    let mut max = f64x4::ZERO;
    for i in (0..quads).step_by(4) {
        max = max.max(lanes(t, i).abs() / lanes(r, i));
    }
    (quads..t.len().min(r.len()))
        .map(|i| t[i].abs() / r[i])
        .fold(max.to_array().into_iter().fold(0.0, Real::max), Real::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn scalar_kick(k: &Kick, vel: &mut [Vector], omega: &mut [Real]) -> Real {
        let mut vmax: Real = 0.0;
        for i in 0..vel.len() {
            let (v, w, s) = k.disk(i, vel[i], omega[i]);
            (vel[i], omega[i]) = (v, w);
            vmax = vmax.max(s);
        }
        vmax
    }

    fn values(n: usize) -> impl Strategy<Value = Vec<Real>> {
        prop::collection::vec(-1e3..1e3f64, n)
    }

    proptest! {
        /// The lanes give the scalar kick's velocities and largest speed bit
        /// for bit, for any length (remainders included) and either mixing.
        #[test]
        fn kick_lanes_match_scalar(
            (n, data) in (0usize..23).prop_flat_map(|n| (Just(n), prop::collection::vec(values(n), 6))),
            masses in prop::collection::vec(0.1..10.0f64, 2 * 23),
            dt in 0.01..1.0f64,
            keep in 0.5..1.0f64,
            gain in 0.0..0.5f64,
            mass_weighted in any::<bool>(),
        ) {
            let vec2 = |a: &[Real], b: &[Real]| a.iter().zip(b).map(|(&x, &y)| Vector::new(x, y)).collect::<Vec<_>>();
            let force = vec2(&data[0], &data[1]);
            let radius: Vec<Real> = data[2].iter().map(|x| 0.5 + x.abs() * 1e-3).collect();
            let k = Kick {
                force: &force,
                torque: &data[3],
                radius: &radius,
                mass: &masses[..n],
                inertia: &masses[23..23 + n],
                dt,
                mix: MixCoefficients { keep, force_gain: gain, torque_gain: 0.5 * gain },
                mass_weighted,
            };
            let (mut v1, mut w1) = (vec2(&data[4], &data[5]), data[5].clone());
            let (mut v2, mut w2) = (v1.clone(), w1.clone());
            let a = k.chunk(0, &mut v1, &mut w1);
            let b = scalar_kick(&k, &mut v2, &mut w2);
            prop_assert_eq!(a.to_bits(), b.to_bits());
            for i in 0..n {
                prop_assert_eq!((v1[i].x.to_bits(), v1[i].y.to_bits(), w1[i].to_bits()),
                    (v2[i].x.to_bits(), v2[i].y.to_bits(), w2[i].to_bits()));
            }
        }

        /// The lanes' max |T|/R is the scalar one over any sub-range.
        #[test]
        fn torque_maximum_matches_scalar(t in values(40), start in 0usize..20, len in 0usize..20) {
            let r: Vec<Real> = t.iter().map(|x| 0.5 + (x * 0.37).sin().abs()).collect();
            let scalar = (start..start + len).map(|i| t[i].abs() / r[i]).fold(0.0, Real::max);
            let range = start..start + len;
            prop_assert_eq!(max_torque_per_radius(&t[range.clone()], &r[range]).to_bits(), scalar.to_bits());
        }
    }
}
