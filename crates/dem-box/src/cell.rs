//! The periodic cell: geometry, fractional coordinates, wrapping and minimum images.

use glam::{DMat2, DVec2, IVec2};
use serde::{Deserialize, Serialize};

use crate::error::CellError;

/// Relative slack on the tilt bound |tilt| ≤ lx/2, so that a cell exactly at
/// the bound after rounding is still accepted.
const TILT_SLACK: f64 = 1e-12;

/// A 2D periodic cell with cell matrix
///
/// h = ⎡L_x  χ ⎤
///     ⎣ 0  L_y⎦
///
/// whose columns are the cell vectors a = (L_x, 0) and b = (χ, L_y)
/// (LAMMPS' upper-triangular form, `xy` = χ). Positions r and fractional
/// coordinates s are related by r = h s; the cell is s ∈ [0, 1)², with its
/// lower-left corner at the origin. The tilt is kept in |χ| ≤ L_x/2: larger
/// tilts are brought back by a Lees–Edwards flip ([`crate::FlipEvent`]).
///
/// The inverse and a Gauss-reduced lattice basis are cached, so that the
/// minimum image is exact for any vector and any allowed tilt.
///
/// ```
/// use dem_box::Cell;
/// use glam::DVec2;
/// let cell = Cell::new(10.0, 5.0, 2.0).unwrap();
/// let s = cell.to_fractional(DVec2::new(7.0, 2.5));
/// assert!((s - DVec2::new(0.6, 0.5)).length() < 1e-15);
/// assert_eq!(cell.area(), 50.0);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "CellParams", into = "CellParams")]
pub struct Cell {
    h: DMat2,
    h_inv: DMat2,
    /// Gauss-reduced basis of the same lattice, as columns.
    reduced: DMat2,
    reduced_inv: DMat2,
    /// Integer matrix with `reduced = h · unimodular`.
    unimodular: [[i32; 2]; 2],
}

/// The serialised form of a [`Cell`]: its three free parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CellParams {
    /// Length of the first cell vector, along x.
    pub lx: f64,
    /// Height of the cell, along y.
    pub ly: f64,
    /// Tilt χ: x component of the second cell vector.
    pub tilt: f64,
}

impl TryFrom<CellParams> for Cell {
    type Error = CellError;
    fn try_from(p: CellParams) -> Result<Self, CellError> {
        Cell::new(p.lx, p.ly, p.tilt)
    }
}

impl From<Cell> for CellParams {
    fn from(c: Cell) -> Self {
        CellParams {
            lx: c.lx(),
            ly: c.ly(),
            tilt: c.tilt(),
        }
    }
}

fn check_finite(name: &'static str, value: f64) -> Result<(), CellError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(CellError::NotFinite { name, value })
    }
}

fn check_length(name: &'static str, value: f64) -> Result<(), CellError> {
    check_finite(name, value)?;
    if value > 0.0 {
        Ok(())
    } else {
        Err(CellError::NonPositiveLength { name, value })
    }
}

fn check_range(name: &'static str, value: f64) -> Result<(), CellError> {
    if (Cell::MIN_LENGTH..=Cell::MAX_LENGTH).contains(&value) {
        Ok(())
    } else {
        Err(CellError::LengthOutOfRange {
            name,
            value,
            min: Cell::MIN_LENGTH,
            max: Cell::MAX_LENGTH,
        })
    }
}

/// Checks the three free parameters of a cell (see [`Cell::new`]).
pub(crate) fn check_params(lx: f64, ly: f64, tilt: f64) -> Result<(), CellError> {
    check_length("lx", lx)?;
    check_length("ly", ly)?;
    check_finite("tilt", tilt)?;
    check_range("lx", lx)?;
    check_range("ly", ly)?;
    if tilt.abs() > 0.5 * lx * (1.0 + TILT_SLACK) {
        return Err(CellError::TiltOutOfRange { tilt, lx });
    }
    Ok(())
}

impl Cell {
    /// Smallest cell length [`Cell::new`] accepts. With both lengths in
    /// [`Cell::MIN_LENGTH`, `Cell::MAX_LENGTH`] (and |tilt| ≤ lx/2) the area,
    /// the squared lengths of the cell vectors, the perpendicular widths and
    /// every entry of h⁻¹ are normal, finite numbers: a 1e-300 cell, whose
    /// area underflows to 0 and whose widths are NaN, is rejected.
    pub const MIN_LENGTH: f64 = 1e-100;

    /// Largest cell length [`Cell::new`] accepts (see [`Cell::MIN_LENGTH`]).
    pub const MAX_LENGTH: f64 = 1e100;

    /// A cell with lengths `lx`, `ly` and tilt `tilt` (|tilt| ≤ lx/2).
    ///
    /// Errors: a length or the tilt not finite, a length not positive or
    /// outside [[`Cell::MIN_LENGTH`], [`Cell::MAX_LENGTH`]], the tilt out of
    /// range.
    ///
    /// ```
    /// use dem_box::{Cell, CellError};
    /// assert!(Cell::new(10.0, 5.0, 2.0).is_ok());
    /// assert!(matches!(Cell::square(1e-300), Err(CellError::LengthOutOfRange { name: "lx", .. })));
    /// ```
    pub fn new(lx: f64, ly: f64, tilt: f64) -> Result<Cell, CellError> {
        check_params(lx, ly, tilt)?;
        Ok(Self::from_matrix_unchecked(DMat2::from_cols(
            DVec2::new(lx, 0.0),
            DVec2::new(tilt, ly),
        )))
    }

    /// Checks the cell's invariants: its parameters pass the checks of
    /// [`Cell::new`], the matrix is upper triangular, and the cached inverse
    /// and reduced basis are those of the matrix (bit for bit).
    ///
    /// Every constructor and deformation of this crate (and deserialisation,
    /// which goes through [`CellParams`] and [`Cell::new`]) only makes cells
    /// that pass; this is a cheap defence for code that receives a cell from
    /// elsewhere.
    ///
    /// ```
    /// let cell = dem_box::Cell::new(3.0, 2.0, -1.2).unwrap();
    /// assert!(cell.validate().is_ok());
    /// ```
    pub fn validate(&self) -> Result<(), CellError> {
        check_params(self.lx(), self.ly(), self.tilt())?;
        if self.h.x_axis.y != 0.0 {
            return Err(CellError::Inconsistent {
                reason: "the cell matrix is not upper triangular",
            });
        }
        if *self != Self::from_matrix_unchecked(self.h) {
            return Err(CellError::Inconsistent {
                reason: "the cached inverse or reduced basis does not match the cell matrix",
            });
        }
        Ok(())
    }

    /// A rectangular cell `lx` × `ly`.
    pub fn rectangular(lx: f64, ly: f64) -> Result<Cell, CellError> {
        Cell::new(lx, ly, 0.0)
    }

    /// A square cell of side `l`.
    pub fn square(l: f64) -> Result<Cell, CellError> {
        Cell::new(l, l, 0.0)
    }

    pub(crate) fn from_matrix_unchecked(h: DMat2) -> Cell {
        let (reduced, unimodular) = gauss_reduce(h);
        Cell {
            h,
            h_inv: h.inverse(),
            reduced,
            reduced_inv: reduced.inverse(),
            unimodular,
        }
    }

    /// The cell matrix h (columns are the cell vectors).
    pub fn matrix(&self) -> DMat2 {
        self.h
    }

    /// The cached inverse h⁻¹.
    pub fn inverse(&self) -> DMat2 {
        self.h_inv
    }

    /// L_x, the length of the first cell vector.
    pub fn lx(&self) -> f64 {
        self.h.x_axis.x
    }

    /// L_y, the height of the cell.
    pub fn ly(&self) -> f64 {
        self.h.y_axis.y
    }

    /// The tilt χ (LAMMPS `xy`).
    pub fn tilt(&self) -> f64 {
        self.h.y_axis.x
    }

    /// Area A = det h = L_x L_y.
    pub fn area(&self) -> f64 {
        self.lx() * self.ly()
    }

    /// Aspect ratio a = L_y / L_x.
    pub fn aspect_ratio(&self) -> f64 {
        self.ly() / self.lx()
    }

    /// Pure-shear strain γ = (1 − a²)/(2a) of the current aspect ratio
    /// (see [`crate::strain_from_aspect`]).
    pub fn pure_shear_strain(&self) -> f64 {
        crate::strain::strain_from_aspect(self.aspect_ratio())
    }

    /// Perpendicular widths (w₁, w₂): the distance between the two faces
    /// s₁ = 0, 1 (w₁ = A/|b|) and between s₂ = 0, 1 (w₂ = A/|a| = L_y).
    pub fn widths(&self) -> DVec2 {
        let a = self.area();
        DVec2::new(a / self.h.y_axis.length(), a / self.h.x_axis.length())
    }

    /// Largest separation for which rounding of fractional differences
    /// ([`Cell::image_by_rounding`]) gives the minimum image: half the
    /// smallest perpendicular width.
    pub fn rounding_range(&self) -> f64 {
        0.5 * self.widths().min_element()
    }

    /// Fractional coordinates s = h⁻¹ r.
    #[inline]
    pub fn to_fractional(&self, r: DVec2) -> DVec2 {
        self.h_inv * r
    }

    /// Cartesian coordinates r = h s.
    #[inline]
    pub fn to_cartesian(&self, s: DVec2) -> DVec2 {
        self.h * s
    }

    /// Lattice vector h k of the integer image k.
    #[inline]
    pub fn lattice_vector(&self, k: IVec2) -> DVec2 {
        self.h * k.as_dvec2()
    }

    /// Wraps `r` into the cell: returns (r′, n) with r = r′ + h n and the
    /// fractional coordinates of r′ in [0, 1)² (up to rounding of the last bit).
    ///
    /// ```
    /// use dem_box::Cell;
    /// use glam::{DVec2, IVec2};
    /// let cell = Cell::square(10.0).unwrap();
    /// let (r, n) = cell.wrap(DVec2::new(-1.0, 23.0));
    /// assert_eq!(n, IVec2::new(-1, 2));
    /// assert!((r - DVec2::new(9.0, 3.0)).length() < 1e-12);
    /// ```
    pub fn wrap(&self, r: DVec2) -> (DVec2, IVec2) {
        let s = self.to_fractional(r);
        let mut n = s.floor();
        // s − floor(s) can round up to exactly 1 for tiny negative s.
        let f = s - n;
        if f.x >= 1.0 {
            n.x += 1.0;
        }
        if f.y >= 1.0 {
            n.y += 1.0;
        }
        let n = n.as_ivec2();
        (r - self.lattice_vector(n), n)
    }

    /// Image by rounding the fractional difference: returns (d − h k, k) with
    /// k = round(h⁻¹ d). It is the minimum image whenever the minimum image
    /// is shorter than [`Cell::rounding_range`]; this is the fast form for
    /// neighbour search, where the cut-off is checked against that range.
    #[inline]
    pub fn image_by_rounding(&self, d: DVec2) -> (DVec2, IVec2) {
        let k = self.to_fractional(d).round().as_ivec2();
        (d - self.lattice_vector(k), k)
    }

    /// Exact minimum image of a separation `d`: the shortest d − h k over all
    /// integer k, for any cell the type allows. Returns (d − h k, k).
    ///
    /// It rounds in a Gauss-reduced basis of the lattice and then checks the
    /// neighbouring lattice points, which covers the closest one.
    ///
    /// ```
    /// use dem_box::Cell;
    /// use glam::DVec2;
    /// let cell = Cell::new(10.0, 3.0, 5.0).unwrap();
    /// let (d, k) = cell.minimum_image(DVec2::new(14.0, 2.9));
    /// // (14, 2.9) − a − b = (−1, −0.1)
    /// assert!((d - DVec2::new(-1.0, -0.1)).length() < 1e-12);
    /// assert_eq!(k, glam::IVec2::new(1, 1));
    /// ```
    pub fn minimum_image(&self, d: DVec2) -> (DVec2, IVec2) {
        let c = (self.reduced_inv * d).round();
        let mut best = (f64::INFINITY, DVec2::ZERO, IVec2::ZERO);
        for i in -1..=1 {
            for j in -1..=1 {
                let kr = IVec2::new(c.x as i32 + i, c.y as i32 + j);
                let v = d - self.reduced * kr.as_dvec2();
                let l2 = v.length_squared();
                if l2 < best.0 {
                    best = (l2, v, kr);
                }
            }
        }
        let [[u00, u01], [u10, u11]] = self.unimodular;
        let kr = best.2;
        // unimodular is stored by columns: column 0 = (u00, u01).
        let k = IVec2::new(u00 * kr.x + u10 * kr.y, u01 * kr.x + u11 * kr.y);
        (best.1, k)
    }
}

/// Lagrange–Gauss reduction of the lattice basis given by the columns of `h`.
/// Returns the reduced basis and the integer matrix U (by columns) with
/// reduced = h U.
fn gauss_reduce(h: DMat2) -> (DMat2, [[i32; 2]; 2]) {
    let mut a = h.x_axis;
    let mut b = h.y_axis;
    // Columns of U: coefficients of a and b in the original basis.
    let mut ua = [1i32, 0];
    let mut ub = [0i32, 1];
    for _ in 0..64 {
        if b.length_squared() < a.length_squared() {
            std::mem::swap(&mut a, &mut b);
            std::mem::swap(&mut ua, &mut ub);
        }
        let mu = (a.dot(b) / a.length_squared()).round();
        if mu == 0.0 {
            break;
        }
        b -= mu * a;
        let m = mu as i32;
        ub = [ub[0] - m * ua[0], ub[1] - m * ua[1]];
    }
    (DMat2::from_cols(a, b), [ua, ub])
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute_force_min(cell: &Cell, d: DVec2) -> f64 {
        // A wide block of images around the rounded original-basis image.
        let k0 = cell.to_fractional(d).round().as_ivec2();
        let mut best = f64::INFINITY;
        for i in -12..=12 {
            for j in -12..=12 {
                let v = d - cell.lattice_vector(k0 + IVec2::new(i, j));
                best = best.min(v.length());
            }
        }
        best
    }

    #[test]
    fn rejects_bad_parameters() {
        assert!(matches!(
            Cell::new(0.0, 1.0, 0.0),
            Err(CellError::NonPositiveLength { name: "lx", .. })
        ));
        assert!(matches!(
            Cell::new(1.0, f64::NAN, 0.0),
            Err(CellError::NotFinite { name: "ly", .. })
        ));
        assert!(matches!(
            Cell::new(1.0, 1.0, 0.6),
            Err(CellError::TiltOutOfRange { .. })
        ));
    }

    #[test]
    fn serde_round_trip_keeps_cache() {
        let cell = Cell::new(3.0, 2.0, -1.2).unwrap();
        let json = serde_json_like(&cell);
        assert_eq!(json, cell);
    }

    fn serde_json_like(cell: &Cell) -> Cell {
        let p: CellParams = cell.clone().into();
        Cell::try_from(p).unwrap()
    }

    proptest! {
        #[test]
        fn minimum_image_is_shortest(
            lx in 1.0f64..10.0,
            aspect in 0.3f64..3.0,
            tilt_frac in -0.5f64..=0.5,
            dx in -40.0f64..40.0,
            dy in -40.0f64..40.0,
        ) {
            let ly = aspect * lx;
            let cell = Cell::new(lx, ly, tilt_frac * lx).unwrap();
            let d = DVec2::new(dx, dy);
            let (m, k) = cell.minimum_image(d);
            let best = brute_force_min(&cell, d);
            prop_assert!((m.length() - best).abs() <= 1e-9 * (1.0 + best),
                "min image {} vs brute force {}", m.length(), best);
            prop_assert!((d - cell.lattice_vector(k) - m).length() < 1e-9);
        }

        #[test]
        fn rounding_agrees_inside_its_range(
            lx in 1.0f64..10.0,
            aspect in 0.3f64..3.0,
            tilt_frac in -0.5f64..=0.5,
            ux in -1.0f64..1.0,
            uy in -1.0f64..1.0,
            kx in -5i32..5,
            ky in -5i32..5,
        ) {
            let cell = Cell::new(lx, aspect * lx, tilt_frac * lx).unwrap();
            let v = DVec2::new(ux, uy) * (0.999 * cell.rounding_range() / 2f64.sqrt());
            let d = v + cell.lattice_vector(IVec2::new(kx, ky));
            let (m, k) = cell.image_by_rounding(d);
            prop_assert!((m - v).length() < 1e-9);
            prop_assert_eq!(k, IVec2::new(kx, ky));
        }

        #[test]
        fn wrap_lands_in_cell(
            lx in 1.0f64..10.0,
            aspect in 0.3f64..3.0,
            tilt_frac in -0.5f64..=0.5,
            x in -100.0f64..100.0,
            y in -100.0f64..100.0,
        ) {
            let cell = Cell::new(lx, aspect * lx, tilt_frac * lx).unwrap();
            let r = DVec2::new(x, y);
            let (w, n) = cell.wrap(r);
            let s = cell.to_fractional(w);
            prop_assert!(s.x >= -1e-12 && s.x < 1.0 + 1e-12 && s.y >= -1e-12 && s.y < 1.0 + 1e-12);
            prop_assert!((w + cell.lattice_vector(n) - r).length() < 1e-9);
        }
    }
}
