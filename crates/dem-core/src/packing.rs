//! Random non-overlapping packings of polydisperse disks (feature
//! `packing`): the starting configuration of a compression. Radii uniform in
//! [r_min, r_max], positions by random sequential placement in a square
//! periodic cell at a packing fraction φ, all drawn from a seeded ChaCha8
//! generator, so a packing is a pure function of its parameters on every
//! platform.

use dem_box::Cell;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::CoreError;
use crate::math::Vector;
use crate::particles::Particles;

/// How the initial packing is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PackingParams {
    /// Number of disks. Default 10 000: ≈ 16 000 contacts per state,
    /// ≈ 1 400 per 15° bin, enough for the per-bin fits; the whole protocol
    /// takes ≈ 1.5 min on two cores
    /// (softshear's default run).
    pub n: usize,
    /// Seed of the portable ChaCha8 generator.
    pub seed: u64,
    /// Smallest radius (in r̄). Default 0.8.
    pub r_min: f64,
    /// Largest radius. Default 1.2.
    pub r_max: f64,
    /// Packing fraction of the random placement. Default 0.4 (random
    /// sequential placement of these disks stalls near 0.5).
    pub packing_fraction: f64,
}

impl Default for PackingParams {
    fn default() -> Self {
        PackingParams {
            n: 10_000,
            seed: 1,
            r_min: 0.8,
            r_max: 1.2,
            packing_fraction: 0.4,
        }
    }
}

/// Attempts per disk before random placement gives up.
pub const MAX_ATTEMPTS: usize = 100_000;

/// The most disks a packing may have: the neighbour list indexes disks
/// with 31 bits.
pub const MAX_DISKS: usize = 1 << 31;

impl PackingParams {
    /// Checks the values: at least 2 and at most [`MAX_DISKS`] disks,
    /// 0 < r_min ≤ r_max, 0 < φ < 0.7.
    pub fn validate(&self) -> Result<(), CoreError> {
        let bad =
            |name: &'static str, value: f64, reason: &'static str| CoreError::InvalidParameter {
                name,
                value,
                reason,
            };
        if self.n < 2 {
            return Err(bad("n", self.n as f64, "need at least 2 disks"));
        }
        if self.n > MAX_DISKS {
            return Err(bad(
                "n",
                self.n as f64,
                "at most 2^31 disks (the neighbour list's index range)",
            ));
        }
        if !(self.r_min > 0.0 && self.r_max >= self.r_min && self.r_max.is_finite()) {
            return Err(bad("r_max", self.r_max, "need 0 < r_min ≤ r_max"));
        }
        if !(self.packing_fraction > 0.0 && self.packing_fraction < 0.7) {
            return Err(bad(
                "packing_fraction",
                self.packing_fraction,
                "random placement needs 0 < φ < 0.7",
            ));
        }
        Ok(())
    }
}

/// Random sequential placement without overlaps in a square periodic cell:
/// radii uniform in [r_min, r_max], drawn first; then every disk is placed
/// at uniformly random positions until it overlaps none placed before.
/// Disks are finally ordered by rows of the placement grid (for memory
/// locality); the result is a pure function of the parameters.
///
/// ```
/// use dem_core::packing::{PackingParams, random_packing};
/// let p = PackingParams { n: 200, seed: 3, ..Default::default() };
/// let (cell, disks) = random_packing(&p).unwrap();
/// assert_eq!(disks.len(), 200);
/// assert!((disks.disk_area() / cell.area() - 0.4).abs() < 1e-12);
/// ```
pub fn random_packing(p: &PackingParams) -> Result<(Cell, Particles), CoreError> {
    p.validate()?;
    let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
    let radii: Vec<f64> = (0..p.n)
        .map(|_| {
            if p.r_max > p.r_min {
                rng.random_range(p.r_min..p.r_max)
            } else {
                p.r_min
            }
        })
        .collect();
    let area: f64 = radii
        .iter()
        .map(|r| std::f64::consts::PI * r * r)
        .sum::<f64>()
        / p.packing_fraction;
    let l = area.sqrt();
    let cell = Cell::square(l)?;
    // Grid of side ≥ 2 r_max: overlapping disks are in neighbouring cells.
    let nb = ((l / (2.0 * p.r_max)).floor() as usize).max(1);
    let w = l / nb as f64;
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); nb * nb];
    let mut pos: Vec<Vector> = Vec::with_capacity(p.n);
    let cell_of = |x: f64| ((x / w) as usize).min(nb - 1);
    for (i, &r) in radii.iter().enumerate() {
        let mut placed = false;
        for _ in 0..MAX_ATTEMPTS {
            let c = Vector::new(rng.random::<f64>() * l, rng.random::<f64>() * l);
            let (gx, gy) = (cell_of(c.x), cell_of(c.y));
            let free = (0..3).all(|dy| {
                (0..3).all(|dx| {
                    let b = ((gy + nb + dy - 1) % nb) * nb + (gx + nb + dx - 1) % nb;
                    grid[b].iter().all(|&j| {
                        let (d, _) = cell.minimum_image(c - pos[j as usize]);
                        d.length() >= r + radii[j as usize]
                    })
                })
            });
            if free {
                grid[gy * nb + gx].push(i as u32);
                pos.push(c);
                placed = true;
                break;
            }
        }
        if !placed {
            return Err(CoreError::Placement {
                index: i,
                n: p.n,
                phi: p.packing_fraction,
                attempts: MAX_ATTEMPTS,
            });
        }
    }
    // Row-major order of the grid cells, then by x, for cache locality.
    let mut order: Vec<usize> = (0..p.n).collect();
    order.sort_by(|&a, &b| {
        let ka = (cell_of(pos[a].y), pos[a].x);
        let kb = (cell_of(pos[b].y), pos[b].x);
        ka.partial_cmp(&kb).unwrap_or(std::cmp::Ordering::Equal)
    });
    let pos = order.iter().map(|&i| pos[i]).collect();
    let radii = order.iter().map(|&i| radii[i]).collect();
    Ok((cell, Particles::new(pos, radii)?))
}
