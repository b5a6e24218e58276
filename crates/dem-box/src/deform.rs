//! Affine deformations of the cell and the displacement fields they apply.

use glam::{DMat2, DVec2, IVec2};
use serde::{Deserialize, Serialize};

use crate::cell::{Cell, check_params};
use crate::error::CellError;

/// Largest |m| of a Lees–Edwards flip χ′ = χ − m L_x that one deformation
/// step may do (2^20): a larger step is an error, so that image labels
/// k′ = (k₁ + m k₂, k₂) stay far from overflow.
pub const MAX_FLIP_SHIFT: i32 = 1 << 20;

/// A Lees–Edwards flip: the tilt left [−L_x/2, L_x/2] and the cell was
/// replaced by the equivalent one with χ′ = χ − m L_x, i.e. b′ = b − m a.
///
/// The lattice is unchanged, so positions, minimum-image vectors and contact
/// histories are unaffected; only fractional coordinates and integer image
/// labels change: an image k = (k₁, k₂) of the old cell is
/// k′ = (k₁ + m k₂, k₂) in the new one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FlipEvent {
    /// Tilt before the flip.
    pub old_tilt: f64,
    /// Tilt after the flip.
    pub new_tilt: f64,
    /// The integer m with χ′ = χ − m L_x.
    pub shift: i32,
}

impl FlipEvent {
    /// Integer label in the flipped cell of the old cell's lattice vector h k.
    pub fn transform_image(&self, k: IVec2) -> IVec2 {
        IVec2::new(k.x + self.shift * k.y, k.y)
    }
}

/// An affine map r ↦ F r about the origin (the cell's lower-left corner),
/// applied to the cell and to be applied to every position. Fractional
/// coordinates are unchanged by it.
///
/// The displacement field it applies is u(r) = (F − I) r; a contact with
/// branch vector l receives the relative displacement (F − I) l, whose
/// tangential part loads the contact's spring.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AffineMap {
    /// Deformation gradient F of this step (relative to the previous cell).
    pub gradient: DMat2,
    /// The Lees–Edwards flip done after the map, if the tilt left its range.
    pub flip: Option<FlipEvent>,
}

impl AffineMap {
    /// Maps a position: F r.
    #[inline]
    pub fn apply(&self, r: DVec2) -> DVec2 {
        self.gradient * r
    }

    /// The affine displacement (F − I) r of a position or a branch vector.
    ///
    /// ```
    /// use dem_box::Cell;
    /// use glam::DVec2;
    /// let mut cell = Cell::square(10.0).unwrap();
    /// let map = cell.scale(0.5).unwrap();
    /// assert_eq!(map.displacement(DVec2::new(2.0, 4.0)), DVec2::new(-1.0, -2.0));
    /// ```
    #[inline]
    pub fn displacement(&self, r: DVec2) -> DVec2 {
        self.gradient * r - r
    }

    /// Applies the map to every position in place and returns the
    /// displacement field it applied.
    pub fn apply_all(&self, positions: &mut [DVec2]) -> Vec<DVec2> {
        positions
            .iter_mut()
            .map(|r| {
                let u = self.displacement(*r);
                *r += u;
                u
            })
            .collect()
    }

    /// Symmetric infinitesimal strain of the step, (F + Fᵀ)/2 − I.
    pub fn small_strain(&self) -> DMat2 {
        (self.gradient + self.gradient.transpose()) * 0.5 - DMat2::IDENTITY
    }
}

fn positive_finite(name: &'static str, value: f64) -> Result<(), CellError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(CellError::InvalidDeformation {
            name,
            value,
            reason: "must be a positive finite number",
        })
    }
}

impl Cell {
    /// Applies an upper-triangular deformation gradient to the cell, flips if
    /// the tilt leaves its range, and returns the map. `name` and `value`
    /// name the deformation parameter in the error returned (the cell left
    /// unchanged) when the deformed cell would not pass [`Cell::new`]'s
    /// checks, or the flip would shift the tilt by more than
    /// [`MAX_FLIP_SHIFT`] cell lengths.
    fn deform_by(
        &mut self,
        gradient: DMat2,
        name: &'static str,
        value: f64,
    ) -> Result<AffineMap, CellError> {
        let h = gradient * self.matrix();
        let (lx, mut tilt) = (h.x_axis.x, h.y_axis.x);
        let mut flip = None;
        if tilt.abs() > 0.5 * lx {
            let turns = (tilt / lx).round();
            if turns.is_nan() || turns.abs() > f64::from(MAX_FLIP_SHIFT) {
                return Err(CellError::InvalidDeformation {
                    name,
                    value,
                    reason: "the step would flip the cell by more than 2^20 cell lengths",
                });
            }
            let shift = turns as i32;
            let old_tilt = tilt;
            tilt -= f64::from(shift) * lx;
            flip = Some(FlipEvent {
                old_tilt,
                new_tilt: tilt,
                shift,
            });
        }
        if check_params(lx, h.y_axis.y, tilt).is_err() || h.x_axis.y != 0.0 {
            return Err(CellError::InvalidDeformation {
                name,
                value,
                reason: "the deformed cell would be degenerate (a length not finite or \
                         outside [Cell::MIN_LENGTH, Cell::MAX_LENGTH])",
            });
        }
        *self =
            Cell::from_matrix_unchecked(DMat2::from_cols(h.x_axis, DVec2::new(tilt, h.y_axis.y)));
        Ok(AffineMap { gradient, flip })
    }

    /// Isotropic scaling by λ: h → λ h, r → λ r. The packing fraction becomes φ/λ².
    pub fn scale(&mut self, lambda: f64) -> Result<AffineMap, CellError> {
        positive_finite("lambda", lambda)?;
        self.deform_by(DMat2::from_diagonal(DVec2::splat(lambda)), "lambda", lambda)
    }

    /// Isotropic scaling to the area `area`.
    pub fn scale_to_area(&mut self, area: f64) -> Result<AffineMap, CellError> {
        positive_finite("area", area)?;
        self.scale((area / self.area()).sqrt())
    }

    /// Isotropic scaling to packing fraction φ = `disk_area` / A, where
    /// `disk_area` = Σ π R² is the total disk area.
    ///
    /// ```
    /// use dem_box::Cell;
    /// let mut cell = Cell::square(10.0).unwrap();
    /// cell.scale_to_packing_fraction(0.8, 40.0).unwrap();
    /// assert!((cell.area() - 50.0).abs() < 1e-12);
    /// ```
    pub fn scale_to_packing_fraction(
        &mut self,
        phi: f64,
        disk_area: f64,
    ) -> Result<AffineMap, CellError> {
        positive_finite("phi", phi)?;
        positive_finite("disk_area", disk_area)?;
        self.scale_to_area(disk_area / phi)
    }

    /// Stretches the axes independently: F = diag(λ_x, λ_y), L_x → λ_x L_x,
    /// L_y → λ_y L_y (the tilt scales with λ_x). The loading of biaxial and
    /// stress-controlled protocols.
    ///
    /// ```
    /// use dem_box::Cell;
    /// let mut cell = Cell::rectangular(10.0, 8.0).unwrap();
    /// let map = cell.stretch_axes(1.01, 0.98).unwrap();
    /// assert!((cell.lx() - 10.1).abs() < 1e-12 && (cell.ly() - 7.84).abs() < 1e-12);
    /// assert!((map.apply(glam::DVec2::new(1.0, 1.0)).y - 0.98).abs() < 1e-15);
    /// assert!(cell.stretch_axes(0.0, 1.0).is_err());
    /// ```
    pub fn stretch_axes(&mut self, lambda_x: f64, lambda_y: f64) -> Result<AffineMap, CellError> {
        positive_finite("lambda_x", lambda_x)?;
        positive_finite("lambda_y", lambda_y)?;
        self.deform_by(
            DMat2::from_diagonal(DVec2::new(lambda_x, lambda_y)),
            "lambda_x",
            lambda_x,
        )
    }

    /// Pure shear at constant area to aspect ratio a = L_y/L_x:
    /// F = diag(f_x, f_y) with f_x f_y = 1, L_x′ = √(A/a), L_y′ = √(A a).
    ///
    /// ```
    /// use dem_box::{Cell, aspect_from_strain};
    /// let mut cell = Cell::square(100.0).unwrap();
    /// cell.pure_shear_to_aspect(aspect_from_strain(0.01)).unwrap();
    /// assert!((cell.pure_shear_strain() - 0.01).abs() < 1e-14);
    /// assert!((cell.area() - 1e4).abs() < 1e-9);
    /// ```
    pub fn pure_shear_to_aspect(&mut self, aspect: f64) -> Result<AffineMap, CellError> {
        positive_finite("aspect", aspect)?;
        let area = self.area();
        let lx = (area / aspect).sqrt();
        let fx = lx / self.lx();
        let fy = 1.0 / fx;
        self.deform_by(DMat2::from_diagonal(DVec2::new(fx, fy)), "aspect", aspect)
    }

    /// Pure shear at constant area to the paper's strain γ, i.e. to aspect
    /// ratio a = √(1 + γ²) − γ.
    pub fn pure_shear_to_strain(&mut self, gamma: f64) -> Result<AffineMap, CellError> {
        if !gamma.is_finite() {
            return Err(CellError::InvalidDeformation {
                name: "gamma",
                value: gamma,
                reason: "must be finite",
            });
        }
        self.pure_shear_to_aspect(crate::strain::aspect_from_strain(gamma))
    }

    /// Simple shear by engineering strain increment Δγ_s along x:
    /// F = [[1, Δγ_s], [0, 1]], χ → χ + Δγ_s L_y. If the tilt leaves
    /// [−L_x/2, L_x/2] the cell is flipped and the returned map reports it.
    ///
    /// **Sign of the shear stress.** The strain increment
    /// ε = (F + Fᵀ)/2 − I = [[0, Δγ_s/2], [Δγ_s/2, 0]] stretches the
    /// direction (1, 1)/√2 and shortens (1, −1)/√2, at −45° from x, by
    /// Δγ_s/2. With the stress σ_ab = (1/A) Σ_c F_a l_b of the contacts
    /// (force F on i, branch vector l = r_i − r_j; compression positive,
    /// dem-core's `Stress`), a packing sheared by positive steps (a
    /// positive accumulated tilt) is loaded most along the shortened
    /// direction: σ_xy < 0, and the major principal stress axis
    /// θ_σ = ½ atan2(2σ_xy, σ_xx − σ_yy) tends to −45° (135° in [0, π)).
    /// A negative Δγ_s gives σ_xy > 0, θ_σ → +45°.
    ///
    /// ```
    /// use dem_box::Cell;
    /// let mut cell = Cell::square(10.0).unwrap();
    /// assert!(cell.simple_shear(0.3).unwrap().flip.is_none());
    /// let map = cell.simple_shear(0.3).unwrap();
    /// let flip = map.flip.unwrap();
    /// assert_eq!(flip.shift, 1);
    /// assert!((cell.tilt() - (-4.0)).abs() < 1e-12);
    /// ```
    pub fn simple_shear(&mut self, dgamma: f64) -> Result<AffineMap, CellError> {
        if !dgamma.is_finite() {
            return Err(CellError::InvalidDeformation {
                name: "dgamma",
                value: dgamma,
                reason: "must be finite",
            });
        }
        self.deform_by(
            DMat2::from_cols(DVec2::new(1.0, 0.0), DVec2::new(dgamma, 1.0)),
            "dgamma",
            dgamma,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn deformation_keeps_fractional_coordinates(
            sx in 0.0f64..1.0, sy in 0.0f64..1.0,
            aspect in 0.8f64..1.2, dg in -0.2f64..0.2, lambda in 0.9f64..1.1,
        ) {
            let mut cell = Cell::new(20.0, 15.0, 3.0).unwrap();
            let s = DVec2::new(sx, sy);
            let mut r = cell.to_cartesian(s);
            for map in [
                cell.scale(lambda).unwrap(),
                cell.pure_shear_to_aspect(aspect).unwrap(),
            ] {
                r = map.apply(r);
            }
            prop_assert!((cell.to_fractional(r) - s).length() < 1e-12);
            let map = cell.simple_shear(dg).unwrap();
            r = map.apply(r);
            // After a flip the fractional coordinates differ, the position does not.
            let (w, _) = cell.wrap(r);
            prop_assert!(cell.minimum_image(w - r).0.length() < 1e-9);
        }

        #[test]
        fn pure_shear_keeps_area(aspect in 0.3f64..3.0) {
            let mut cell = Cell::rectangular(275.0, 280.0).unwrap();
            let a0 = cell.area();
            cell.pure_shear_to_aspect(aspect).unwrap();
            prop_assert!(((cell.area() - a0) / a0).abs() < 1e-14);
            prop_assert!(((cell.aspect_ratio() - aspect) / aspect).abs() < 1e-14);
        }
    }

    #[test]
    fn flip_preserves_lattice_and_relabels_images() {
        let mut cell = Cell::new(10.0, 8.0, 4.5).unwrap();
        let before = cell.clone();
        let map = cell.simple_shear(0.1).unwrap();
        let flip = map.flip.expect("tilt 5.3 > 5 must flip");
        assert_eq!(flip.shift, 1);
        for k in [IVec2::new(1, 0), IVec2::new(0, 1), IVec2::new(-2, 3)] {
            let old = map.apply(before.lattice_vector(k));
            let new = cell.lattice_vector(flip.transform_image(k));
            assert!((old - new).length() < 1e-12);
        }
    }

    #[test]
    fn invalid_parameters_are_errors() {
        let mut cell = Cell::square(1.0).unwrap();
        assert!(cell.scale(-1.0).is_err());
        assert!(cell.pure_shear_to_aspect(0.0).is_err());
        assert!(cell.simple_shear(f64::INFINITY).is_err());
        assert_eq!(cell, Cell::square(1.0).unwrap());
    }
}
