//! Strain measures of pure shear at constant area.
//!
//! The aspect ratio is a = L_y/L_x, starting from a = 1 (square) and
//! decreasing, so y is the compressed axis. The paper's engineering strain is
//!
//! γ = (1 − a²)/(2a) = sinh(ln(1/a)),
//!
//! exactly twice the Green–Lagrange shear strain in the frame rotated by 45°
//! (with F = diag(1/√a, √a), E = (FᵀF − I)/2, γ = E_xx − E_yy). Its inverse is
//!
//! a = √(1 + γ²) − γ = 1/(√(1 + γ²) + γ),
//!
//! evaluated in the second form, which has no cancellation.

/// Engineering pure-shear strain γ = (1 − a²)/(2a) of a cell with aspect ratio a = L_y/L_x.
///
/// ```
/// let g = dem_box::strain_from_aspect(0.9950125);
/// assert!((g - 0.005).abs() < 1e-7);
/// ```
pub fn strain_from_aspect(aspect: f64) -> f64 {
    (1.0 - aspect * aspect) / (2.0 * aspect)
}

/// Aspect ratio a = √(1 + γ²) − γ that a square reaches at pure-shear strain γ.
///
/// ```
/// let a = dem_box::aspect_from_strain(0.01);
/// assert!((a - 0.9900500).abs() < 1e-7);
/// assert!((dem_box::strain_from_aspect(a) - 0.01).abs() < 1e-15);
/// ```
pub fn aspect_from_strain(gamma: f64) -> f64 {
    1.0 / ((1.0 + gamma * gamma).sqrt() + gamma)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn paper_reference_values() {
        for (g, a) in [(0.005, 0.9950125), (0.01, 0.9900500), (0.015, 0.9851125)] {
            assert!((aspect_from_strain(g) - a).abs() < 5e-8, "γ = {g}");
        }
    }

    proptest! {
        #[test]
        fn inverse_round_trip(g in -0.5f64..0.5) {
            let a = aspect_from_strain(g);
            prop_assert!((strain_from_aspect(a) - g).abs() < 1e-14);
        }
    }
}
