//! The one place that chooses precision and dimension.
//!
//! f64 throughout: the 1e-8 force-balance criterion is out of reach in f32.

/// Scalar type of every physical quantity.
pub type Real = f64;
/// 2D vector type of positions, velocities and forces.
pub type Vector = glam::DVec2;
/// Integer 2D vector of periodic image labels.
pub type Image = glam::IVec2;

/// The tangent t = ẑ × n = (−n_y, n_x) of a unit normal n.
#[inline]
pub fn perp(n: Vector) -> Vector {
    Vector::new(-n.y, n.x)
}
