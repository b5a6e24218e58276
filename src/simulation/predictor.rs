//! The shear predictor: where the relaxation of a shear step starts.
//!
//! Without a predictor
//! ([`ShearParams::predictor`](crate::ShearParams::predictor) = `None`, the
//! default) the relaxation of shear step k+1 starts from the affine map of
//! state k and has to find the step's non-affine displacements itself. A
//! predictor guesses them from the previous step: it starts from the affine
//! map of state k plus the previous step's non-affine displacement field,
//! scaled to the new strain increment:
//!
//! u_na,i(k) = x_i(k) − F_k x_i(k−1)  (minimum image in the cell of state k),
//! Δθ_na,i(k) = θ_i(k) − θ_i(k−1),
//!
//! x_i ← F_{k+1} x_i(k) + s u_na,i(k),  θ_i ← θ_i(k) + s Δθ_na,i(k),
//!
//! with F_k the affine map of step k (the deformation from the cell of
//! state k−1 to that of state k, [`ShearProtocol::step_map`](crate::ShearProtocol::step_map)) and
//! s = [`Predictor::scale`] · Δγ_{k+1}/Δγ_k (the protocol's steps are equal,
//! so s is the scale). The affine map turns no disk (dem-core maps the
//! positions only), so all of θ(k) − θ(k−1) counts as non-affine: for pure
//! shear, whose gradient is symmetric, that is all of it; for simple shear
//! it includes the disks' mean turn with the flow's vorticity (−Δγ/2 per
//! step), which the relaxation has to make and the predictor predicts
//! with the rest.
//!
//! Nothing else depends on the protocol: F_k is [`ShearProtocol::step_map`](crate::ShearProtocol::step_map)'s, pure
//! shear's or simple shear's, and a Lees–Edwards flip between the states
//! changes the cell's basis but not its lattice, so the minimum image of
//! x_i(k) − F_k x_i(k−1) in the cell of state k is the same.
//!
//! The field is computed from the two stored states k−1 and k only
//! ([`NonAffineField::between`]), so an interrupted run that reads them back
//! predicts exactly what the uninterrupted run predicted: a run with a
//! predictor is still a pure function of its configuration. Step 1 has no
//! previous shear step and is not predicted.
//!
//! The guess is rough: consecutive non-affine fields have a cosine of about
//! 0.5 (every step is a sum of independent local rearrangements), and the
//! predictor saves 7–12 % of FIRE's iterations while lowering the
//! saturated τ/p (`docs/predictor.md`): it is an option, not the default.
//!
//! ## What the springs see
//!
//! The tangential springs come from displacements between force
//! evaluations (Δξ = d Δφ − ρ_i Δθ_i − ρ_j Δθ_j, `dem_core::contact_law`),
//! never from velocities, so a predicted move is loaded like any other
//! move of the disks. [`NonAffineField::apply`] keeps the order of the
//! relaxation it short-cuts:
//!
//! 1. it evaluates the forces at the affinely mapped state, so the springs
//!    take the affine step exactly as without a predictor (the arc d Δφ of
//!    the affine turn of every branch vector with
//!    [`SpringLoading::Affine`](crate::SpringLoading::Affine), nothing after
//!    [`System::rereference_springs`] with
//!    [`SpringLoading::RelaxationOnly`](crate::SpringLoading::RelaxationOnly)),
//!    capped at μ f_n, with contacts the affine step opened deleted and
//!    contacts it closed created at ξ = 0: the state at which FIRE would
//!    start;
//! 2. it moves the disks by s u_na and turns them by s Δθ_na, and the next
//!    evaluation (the relaxation's first) loads every contact that still
//!    touches with the tangential displacement of its contact points,
//!    d′ Δφ − ρ′_i s Δθ_na,i − ρ′_j s Δθ_na,j, where Δφ is the turn of the
//!    branch vector by the relative predicted displacement and d′, ρ′ are
//!    the distance and lever arms at the predicted position: the move is
//!    one step of the relaxation, a long one.
//!
//! The relaxation would have reached the same place in thousands of short
//! steps, each loading the springs and capping them at μ f_n. A contact
//! that sticks all the way ends with the same spring to first order in the
//! displacement (the sum of d Δφ over the path differs from one d′ Δφ by the
//! change of d, ≈ δ/R ≈ 1 % of the increment). A contact that slides
//! monotonically ends at the cap μ f_n′/k_t of its final normal force on
//! either path. The jump differs where the path is not monotonic: a
//! contact that slides and then turns back, or one whose normal force dips
//! along the way (the path would have lowered its spring with the cap), and
//! a contact that closes during the move starts with ξ = 0 at the
//! predicted position, without the tangential displacement since its first
//! touch (every relaxation step makes that approximation at its own
//! scale). Most of all, where the prediction is wrong the jump moves
//! contact points that the relaxation would not have moved: contacts pushed
//! past μ f_n slide, and the relaxation that follows restores force balance
//! but not the tangential load that sliding released. So a predicted run
//! ends in a different, equally balanced frictional state (the path of a
//! frictional packing selects its state), measurably one of lower shear
//! stress: every variant measured lowers τ/p after a predicted step, the
//! exact next field does not (`docs/predictor.md`).

use dem_box::{AffineMap, Cell};
use dem_core::{CoreError, Dashpots, Particles, Real, System, Vector};
use serde::{Deserialize, Serialize};

use crate::error::Result;

/// The predictor of a shear step's relaxation ([`crate::ShearParams::predictor`]).
///
/// ```
/// let p = softshear::predictor::Predictor::default();
/// assert_eq!(p.scale, 1.0);
/// assert_eq!(p.max_displacement, None);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Predictor {
    /// Factor on the previous step's non-affine field, relative to the
    /// ratio of the strain increments. Default 1.
    pub scale: f64,
    /// Predict only when the previous step's largest non-affine
    /// displacement is at most this (in units of r̄): a step after a plastic
    /// rearrangement starts from the affine map. `None` (default): always.
    pub max_displacement: Option<f64>,
}

impl Default for Predictor {
    fn default() -> Self {
        Predictor {
            scale: 1.0,
            max_displacement: None,
        }
    }
}

/// A non-affine displacement field: per disk a displacement and a rotation.
#[derive(Debug, Clone, PartialEq)]
pub struct NonAffineField {
    displacements: Vec<Vector>,
    rotations: Vec<Real>,
}

impl NonAffineField {
    /// The non-affine part of the step from `before` to `after`, whose
    /// affine map is `map`, with `cell` the cell of `after`:
    /// u_i = x_i(after) − F x_i(before), reduced to its minimum image in
    /// `cell` (the positions may have been wrapped across the cell between
    /// the two states), and Δθ_i = θ_i(after) − θ_i(before).
    ///
    /// Disk sets of different sizes are [`CoreError::LengthMismatch`].
    ///
    /// ```
    /// use dem_box::Cell;
    /// use dem_core::{Particles, Vector};
    /// use softshear::predictor::NonAffineField;
    /// let mut cell = Cell::square(10.0).unwrap();
    /// let before = Particles::new(vec![Vector::new(2.0, 2.0), Vector::new(9.9, 5.0)], vec![1.0, 1.0]).unwrap();
    /// let map = cell.scale(0.5).unwrap(); // the cell is now 5 × 5
    /// // Disk 0 moved 0.1 beyond the map; disk 1 was wrapped across x = 0.
    /// let after = Particles::new(vec![Vector::new(1.1, 1.0), Vector::new(0.05, 2.5)], vec![1.0, 1.0]).unwrap();
    /// let u = NonAffineField::between(&before, &map, &after, &cell).unwrap();
    /// assert!((u.displacements()[0] - Vector::new(0.1, 0.0)).length() < 1e-12);
    /// assert!((u.displacements()[1] - Vector::new(0.1, 0.0)).length() < 1e-12);
    /// assert!((u.max_displacement() - 0.1).abs() < 1e-12);
    /// ```
    pub fn between(
        before: &Particles,
        map: &AffineMap,
        after: &Particles,
        cell: &Cell,
    ) -> Result<NonAffineField> {
        if before.len() != after.len() {
            return Err(CoreError::LengthMismatch {
                what: "disks of the later state",
                got: after.len(),
                expected: before.len(),
            }
            .into());
        }
        let displacements = before
            .positions()
            .iter()
            .zip(after.positions())
            .map(|(&x0, &x1)| cell.minimum_image(x1 - map.apply(x0)).0)
            .collect();
        let rotations = before
            .angles()
            .iter()
            .zip(after.angles())
            .map(|(&t0, &t1)| t1 - t0)
            .collect();
        Ok(NonAffineField {
            displacements,
            rotations,
        })
    }

    /// The displacement u_i of every disk.
    pub fn displacements(&self) -> &[Vector] {
        &self.displacements
    }

    /// The rotation Δθ_i of every disk.
    pub fn rotations(&self) -> &[Real] {
        &self.rotations
    }

    /// The largest |u_i| (0 for no disks).
    pub fn max_displacement(&self) -> Real {
        self.displacements
            .iter()
            .map(|u| u.length())
            .fold(0.0, Real::max)
    }

    /// Moves the disks of `sys` by `scale` times the field, after
    /// evaluating the forces where they are; the next force evaluation loads
    /// the springs with the move (the module docs say what the springs see).
    /// Velocities are left as they are (a relaxer stops the disks first).
    ///
    /// A field of another size is [`CoreError::LengthMismatch`]; a
    /// non-finite scale is [`CoreError::InvalidParameter`].
    ///
    /// ```
    /// use dem_box::Cell;
    /// use dem_core::{ContactParams, Particles, System, Vector};
    /// use softshear::predictor::NonAffineField;
    /// let cell = Cell::square(20.0).unwrap();
    /// let at = |x: f64| Particles::new(vec![Vector::new(5.0, 5.0), Vector::new(x, 5.0)], vec![1.0, 1.0]).unwrap();
    /// let map = cell.clone().scale(1.0).unwrap(); // no strain
    /// let u = NonAffineField::between(&at(6.9), &map, &at(6.8), &cell).unwrap();
    /// let mut sys = System::new(cell, at(6.9), ContactParams::default(), 0.3).unwrap();
    /// u.apply(&mut sys, 0.5).unwrap();
    /// assert!((sys.particles().positions()[1].x - 6.85).abs() < 1e-12);
    /// ```
    pub fn apply(&self, sys: &mut System, scale: Real) -> Result<(), CoreError> {
        let n = sys.particles().len();
        if self.displacements.len() != n {
            return Err(CoreError::LengthMismatch {
                what: "non-affine field",
                got: self.displacements.len(),
                expected: n,
            });
        }
        if !scale.is_finite() {
            return Err(CoreError::InvalidParameter {
                name: "predictor scale",
                value: scale,
                reason: "must be finite",
            });
        }
        // 1. The springs take what moved the disks since the last
        //    evaluation (the affine step), as the relaxation's first
        //    evaluation would.
        sys.compute_forces(Dashpots::Off)?;
        // 2. The predicted move, loaded at the next evaluation.
        let q = sys.particles_mut().view_mut();
        for (x, u) in q.pos.iter_mut().zip(&self.displacements) {
            *x += scale * *u;
        }
        for (t, r) in q.theta.iter_mut().zip(&self.rotations) {
            *t += scale * *r;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use dem_box::Cell;
    use dem_core::{ContactParams, Dashpots, Particles, System, Vector};

    use super::NonAffineField;

    /// The signed angle from a to b.
    fn angle(a: Vector, b: Vector) -> f64 {
        a.perp_dot(b).atan2(a.dot(b))
    }

    /// Two unit disks, the spring after the affine step and after a
    /// predicted move, against the law written out by hand:
    /// ξ = ξ_affine + d′ Δφ − ρ′_i s Δθ_i − ρ′_j s Δθ_j, each increment at
    /// the geometry where it ends, f_t = −k_t ξ while it sticks.
    #[test]
    fn a_predicted_move_loads_the_spring_like_a_relaxation_step() {
        let params = ContactParams::default();
        let (r0, r1) = (Vector::new(5.0, 5.0), Vector::new(6.3, 6.35));
        let disks = |a: Vector, b: Vector| Particles::new(vec![a, b], vec![1.0, 1.0]).unwrap();
        let mut sys = System::new(Cell::square(20.0).unwrap(), disks(r0, r1), params, 0.3).unwrap();
        sys.compute_forces(Dashpots::Off).unwrap();
        assert_eq!(sys.history()[0].xi, 0.0, "a new contact starts unloaded");
        let map = sys.deform(|c| c.pure_shear_to_aspect(0.99)).unwrap();

        // The previous step's field: disk 1 moved by u, the disks turned.
        let u = Vector::new(0.004, -0.003);
        let (dth0, dth1) = (0.002, -0.001);
        let before = disks(r0, r1);
        let mut after = disks(r0, r1 + u);
        after.angles_mut().copy_from_slice(&[dth0, dth1]);
        let identity = Cell::square(20.0).unwrap().scale(1.0).unwrap();
        let field = NonAffineField::between(&before, &identity, &after, sys.cell()).unwrap();
        let s = 0.5;
        field.apply(&mut sys, s).unwrap();
        sys.compute_forces(Dashpots::Off).unwrap();

        // By hand: the branch vector r_01 = r_0 − r_1 turns with the map,
        // then with the predicted relative move −s u.
        let l0 = r0 - r1;
        let la = map.apply(r0) - map.apply(r1);
        let xi_affine = la.length() * angle(l0, la);
        let lp = la - s * u;
        let d = lp.length();
        let lever = 1.0 - 0.5 * (2.0 - d);
        let xi = xi_affine + d * angle(la, lp) - lever * s * dth0 - lever * s * dth1;
        let h = sys.history()[0];
        assert!(
            xi_affine.abs() > 1e-3 && (xi - xi_affine).abs() > 1e-3,
            "both parts count"
        );
        assert!(
            (h.xi - xi).abs() < 1e-14,
            "ξ = {xi} by hand, {} in the kernel",
            h.xi
        );
        assert!(
            (h.n_prev - lp / d).length() < 1e-15,
            "the normal at the predicted position"
        );
        // It sticks: f_t = −k_t ξ, below the cap μ k_n δ′.
        let ft = -params.kt() * xi;
        assert!(ft.abs() < params.mu * params.kn * (2.0 - d));
        let t = Vector::new(-lp.y / d, lp.x / d);
        let force = params.kn * (2.0 - d) * (lp / d) + ft * t;
        assert!((sys.particles().forces()[0] - force).length() < 1e-14);
        assert!((sys.particles().torques()[0] + lever * ft).abs() < 1e-14);
    }

    /// A predicted move longer than the spring can hold slides the contact:
    /// the spring ends at the Coulomb cap of the normal force at the
    /// predicted position, μ k_n δ′ / k_t, with the sign of the move.
    #[test]
    fn a_long_predicted_move_slides_the_contact_to_the_cap() {
        let params = ContactParams::default();
        let (r0, r1) = (Vector::new(5.0, 5.0), Vector::new(6.9, 5.0));
        let disks = |a: Vector, b: Vector| Particles::new(vec![a, b], vec![1.0, 1.0]).unwrap();
        let cell = Cell::square(20.0).unwrap();
        let mut sys = System::new(cell.clone(), disks(r0, r1), params, 0.3).unwrap();
        let u = Vector::new(0.0, 0.3);
        let identity = cell.clone().scale(1.0).unwrap();
        let field =
            NonAffineField::between(&disks(r0, r1), &identity, &disks(r0, r1 + u), &cell).unwrap();
        field.apply(&mut sys, 1.0).unwrap();
        sys.compute_forces(Dashpots::Off).unwrap();
        let lp = r0 - (r1 + u);
        let d = lp.length();
        // The branch vector turned anticlockwise (Δφ > 0) by more than the
        // cap allows: the spring is positive and held at the cap, the force
        // on disk 0 along −t.
        let cap = params.mu * params.kn * (2.0 - d) / params.kt();
        assert!(
            d * angle(r0 - r1, lp) > 2.0 * cap,
            "the move exceeds the cap"
        );
        let h = sys.history()[0];
        assert!((h.xi - cap).abs() < 1e-14, "ξ = {}, cap {cap}", h.xi);
        let t = Vector::new(-lp.y / d, lp.x / d);
        let force = params.kn * (2.0 - d) * (lp / d) - params.kt() * cap * t;
        assert!((sys.particles().forces()[0] - force).length() < 1e-14);
    }

    #[test]
    fn fields_of_other_sizes_and_bad_scales_are_errors() {
        let cell = Cell::square(20.0).unwrap();
        let identity = cell.clone().scale(1.0).unwrap();
        let one = Particles::new(vec![Vector::new(5.0, 5.0)], vec![1.0]).unwrap();
        let two = Particles::new(
            vec![Vector::new(5.0, 5.0), Vector::new(9.0, 5.0)],
            vec![1.0, 1.0],
        )
        .unwrap();
        assert!(NonAffineField::between(&one, &identity, &two, &cell).is_err());
        let mut sys =
            System::new(cell.clone(), two.clone(), ContactParams::default(), 0.3).unwrap();
        let small = NonAffineField::between(&one, &identity, &one, &cell).unwrap();
        assert!(small.apply(&mut sys, 1.0).is_err());
        let field = NonAffineField::between(&two, &identity, &two, &cell).unwrap();
        assert!(field.apply(&mut sys, f64::NAN).is_err());
        assert!(field.apply(&mut sys, 1.0).is_ok());
    }
}
