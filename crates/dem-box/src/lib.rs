//! # dem-box: the deformable periodic 2D cell
//!
//! The cell is the 2×2 matrix h = [[L_x, χ], [0, L_y]] whose columns are the
//! cell vectors a = (L_x, 0) and b = (χ, L_y); positions are r = h s with
//! fractional coordinates s ∈ [0, 1)². This crate owns everything that only
//! depends on the cell: fractional ↔ Cartesian maps, wrapping, minimum images
//! (exact in any allowed cell), affine deformations and strain measures.
//!
//! ## Minimum image
//! For a separation d the minimum image is d − h k with the integer k that
//! makes it shortest. Rounding k = round(h⁻¹ d) is exact when the image is
//! shorter than half the smallest perpendicular width (w₁ = A/|b|,
//! w₂ = L_y) — the fast path used by neighbour search
//! ([`Cell::image_by_rounding`]); [`Cell::minimum_image`] is exact for any d.
//!
//! ## Deformations
//! All deformations are affine maps r → F r about the origin that keep
//! fractional coordinates; each returns the [`AffineMap`] it applied, whose
//! displacement field (F − I) r loads contact springs:
//! - isotropic scaling F = λ I (φ → φ/λ²),
//! - pure shear at constant area to aspect ratio a = L_y/L_x,
//!   F = diag(f, 1/f), with the paper's strain γ = (1 − a²)/(2a)
//!   ([`strain_from_aspect`], [`aspect_from_strain`]),
//! - simple shear by tilt, F = [[1, Δγ], [0, 1]], kept in |χ| ≤ L_x/2 by an
//!   explicit, reported Lees–Edwards flip ([`FlipEvent`]).
//!
//! ## Validation
//! Every cell is valid by construction: [`Cell::new`] (and deserialisation,
//! which goes through it) rejects non-finite or non-positive lengths,
//! lengths outside [[`Cell::MIN_LENGTH`], [`Cell::MAX_LENGTH`]] (so the area,
//! the widths and h⁻¹ are normal numbers) and tilts beyond L_x/2, and a
//! deformation that would leave that range, or flip by more than
//! [`MAX_FLIP_SHIFT`] cell lengths, is an error that leaves the cell as it
//! was. [`Cell::validate`] re-checks the invariants and the cached inverse.
//!
//! ```
//! use dem_box::{Cell, aspect_from_strain};
//! use glam::DVec2;
//! let mut cell = Cell::square(100.0).unwrap();
//! let mut r = DVec2::new(50.0, 50.0);
//! let map = cell.pure_shear_to_strain(0.01).unwrap();
//! r = map.apply(r);
//! assert!((cell.aspect_ratio() - aspect_from_strain(0.01)).abs() < 1e-15);
//! assert!((cell.to_fractional(r) - DVec2::splat(0.5)).length() < 1e-15);
//! ```

/// The README's code blocks, compiled as doctests (`cargo test --doc`).
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;

mod cell;
mod deform;
mod error;
mod strain;

pub use cell::{Cell, CellParams};
pub use deform::{AffineMap, FlipEvent, MAX_FLIP_SHIFT};
pub use error::CellError;
pub use strain::{aspect_from_strain, strain_from_aspect};
