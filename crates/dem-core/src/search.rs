//! The pair search: every pair (i < j, k) of disks closer than a cut-off,
//! by binning in fractional coordinates.
//!
//! Bins are laid out in fractional coordinates with at least r_c of
//! perpendicular width each (w₁/n₁ ≥ r_c, w₂/n₂ ≥ r_c), which is correct for
//! any tilt; with fewer than three bins along an axis the search falls back
//! to all pairs over a block of images. The grid has at most about four bins
//! per disk (wider bins in a huge dilute cell, which find the same pairs).
//! The binned search visits each pair of neighbouring bins once (a bin with
//! itself and four of its eight neighbours) and then orders the pairs by a
//! counting sort on i; visiting the full stencil and keeping j > i did every
//! distance test twice.
//!
//! ## Invariants
//! - The result is every pair (i < j, k) with |r_i − r_j − h k| < r_c,
//!   once, sorted by (i, j, k), whatever the binning (the binned search
//!   equals the all-images one: tested below).
//! - Pairs at exactly zero distance are reported (the first by (i, j)), so
//!   that the caller can refuse a contact without a normal.

use dem_box::Cell;
use rayon::prelude::*;

use crate::math::{Image, Real, Vector};

/// A pair (i < j, k) found by the search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FoundPair {
    pub(crate) i: u32,
    pub(crate) j: u32,
    pub(crate) image: Image,
}

impl FoundPair {
    /// The pair of disks a and c ≠ a at separation r_a − r_c − h k, stored
    /// with i < j (as (c, a, −k) if c < a).
    #[inline]
    fn new(a: u32, c: u32, k: Image) -> FoundPair {
        if a < c {
            FoundPair {
                i: a,
                j: c,
                image: k,
            }
        } else {
            FoundPair {
                i: c,
                j: a,
                image: -k,
            }
        }
    }
}

/// Bin `b + d` on a periodic axis of `n` bins and the image shift (−1, 0, 1)
/// of reaching it across the boundary.
#[inline]
fn wrap_bin(b: usize, d: i32, n: usize) -> (usize, i32) {
    if d < 0 && b == 0 {
        (n - 1, -1)
    } else if d > 0 && b + 1 == n {
        (0, 1)
    } else {
        ((b as isize + d as isize) as usize, 0)
    }
}

/// What a pair search found: the pairs, and the first (smallest (i, j))
/// pair of disks at exactly zero distance, which has no contact normal.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Found {
    /// All pairs (i < j, k) within the cut-off, sorted by (i, j, k).
    pub(crate) pairs: Vec<FoundPair>,
    /// The smallest (i, j) at zero distance, if any.
    pub(crate) coincident: Option<(u32, u32)>,
}

/// The pairs one task of the binned search found, and its first pair at
/// zero distance.
type TaskPairs = (Vec<FoundPair>, Option<(u32, u32)>);

/// The smaller of two optional (i, j) pairs.
fn first_of(a: Option<(u32, u32)>, b: Option<(u32, u32)>) -> Option<(u32, u32)> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, None) => a,
        (None, b) => b,
    }
}

/// Bins per axis for `n` disks in a cell of perpendicular widths `w`: as
/// many bins at least `cutoff` wide as fit, but at most about four per disk
/// (and at least 3 × 3), so that a huge dilute cell (1e15 wide with unit
/// disks) neither overflows the bin count nor allocates ~(w/r_c)² bins.
/// Wider bins find the same pairs; a dense packing has fewer bins than
/// disks, so the cap never binds there. Fewer than 3 along an axis means
/// the cell is too narrow for bins.
fn bin_counts(w: Vector, cutoff: Real, n: usize) -> [usize; 2] {
    let (fx, fy) = ((w.x / cutoff).floor(), (w.y / cutoff).floor());
    let cap = (4.0 * n as Real).max(9.0);
    if fx >= 3.0 && fy >= 3.0 && fx * fy > cap {
        let shrink = (cap / (fx * fy)).sqrt();
        let bx = (fx * shrink)
            .floor()
            .clamp(3.0, fx.min((cap / 3.0).floor()));
        let by = (cap / bx).floor().clamp(3.0, fy);
        return [bx as usize, by as usize];
    }
    [fx as usize, fy as usize]
}

/// All pairs (i < j, k) with |r_i − r_j − h k| < cutoff, sorted by (i, j, k),
/// and the first pair at zero distance. Positions must be wrapped into the
/// cell.
pub(crate) fn find_pairs(cell: &Cell, pos: &[Vector], cutoff: Real) -> Found {
    let nb = bin_counts(cell.widths(), cutoff, pos.len());
    if nb[0] < 3 || nb[1] < 3 || cutoff >= cell.rounding_range() {
        return find_pairs_all_images(cell, pos, cutoff);
    }
    let n = pos.len();
    let bin_of = |r: Vector| {
        let s = cell.to_fractional(r);
        let bx = ((s.x * nb[0] as Real) as usize).min(nb[0] - 1);
        let by = ((s.y * nb[1] as Real) as usize).min(nb[1] - 1);
        (bx, by)
    };
    // Counting sort of disks into bins, keeping index order inside a bin.
    let nbins = nb[0] * nb[1];
    let bins: Vec<(usize, usize)> = pos.iter().map(|r| bin_of(*r)).collect();
    let mut start = vec![0usize; nbins + 1];
    for &(bx, by) in &bins {
        start[by * nb[0] + bx + 1] += 1;
    }
    for b in 0..nbins {
        start[b + 1] += start[b];
    }
    let mut fill = start.clone();
    let mut members = vec![0u32; n];
    for (i, &(bx, by)) in bins.iter().enumerate() {
        let b = by * nb[0] + bx;
        members[fill[b]] = i as u32;
        fill[b] += 1;
    }
    let cut2 = cutoff * cutoff;
    // Half stencil: a bin's own later members and four of its eight
    // neighbours, so that every pair of bins is visited once (with at least
    // three bins per axis no two offsets reach the same pair of bins through
    // the same image, and a bin is never its own neighbour). The
    // image of a neighbour follows from the bin offset: a bin reached across
    // the boundary holds the images shifted by one lattice vector, and the
    // image within the cut-off is unique.
    const HALF: [(i32, i32); 4] = [(1, 0), (-1, 1), (0, 1), (1, 1)];
    let rows_per_task = 4;
    let found: Vec<TaskPairs> = (0..nb[1].div_ceil(rows_per_task))
        .into_par_iter()
        .map(|t| {
            let mut out = Vec::new();
            let mut coincident = None;
            for by in t * rows_per_task..((t + 1) * rows_per_task).min(nb[1]) {
                for bx in 0..nb[0] {
                    let b = by * nb[0] + bx;
                    let own = &members[start[b]..start[b + 1]];
                    let neighbours = HALF.map(|(dx, dy)| {
                        let (xb, kx) = wrap_bin(bx, dx, nb[0]);
                        let (yb, ky) = wrap_bin(by, dy, nb[1]);
                        let k = Image::new(kx, ky);
                        let c = yb * nb[0] + xb;
                        (&members[start[c]..start[c + 1]], cell.lattice_vector(k), k)
                    });
                    for (p, &a) in own.iter().enumerate() {
                        let ra = pos[a as usize];
                        // Members are in index order, so a < c here.
                        for &c in &own[p + 1..] {
                            let d2 = (ra - pos[c as usize]).length_squared();
                            if d2 < cut2 {
                                let f = FoundPair::new(a, c, Image::ZERO);
                                if d2 == 0.0 {
                                    coincident = first_of(coincident, Some((f.i, f.j)));
                                }
                                out.push(f);
                            }
                        }
                        for (others, offset, k) in &neighbours {
                            for &c in *others {
                                let d2 = (ra - pos[c as usize] - *offset).length_squared();
                                if d2 < cut2 {
                                    let f = FoundPair::new(a, c, *k);
                                    if d2 == 0.0 {
                                        coincident = first_of(coincident, Some((f.i, f.j)));
                                    }
                                    out.push(f);
                                }
                            }
                        }
                    }
                }
            }
            (out, coincident)
        })
        .collect();
    let coincident = found.iter().fold(None, |c, (_, d)| first_of(c, *d));
    let found = found.into_iter().map(|(f, _)| f).collect();
    Found {
        pairs: sorted_by_pair(n, found),
        coincident,
    }
}

/// The pairs of `found` sorted by (i, j, k): a counting sort by i, then each
/// disk's few pairs by (j, k).
fn sorted_by_pair(n: usize, found: Vec<Vec<FoundPair>>) -> Vec<FoundPair> {
    let mut start = vec![0usize; n + 1];
    for p in found.iter().flatten() {
        start[p.i as usize + 1] += 1;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut out = vec![FoundPair::new(0, 1, Image::ZERO); start[n]];
    let mut fill = start.clone();
    for p in found.into_iter().flatten() {
        out[fill[p.i as usize]] = p;
        fill[p.i as usize] += 1;
    }
    for i in 0..n {
        out[start[i]..start[i + 1]].sort_unstable_by_key(|p| (p.j, p.image.x, p.image.y));
    }
    out
}

/// All-pairs search over a block of images, for cells too small for bins.
fn find_pairs_all_images(cell: &Cell, pos: &[Vector], cutoff: Real) -> Found {
    let w = cell.widths().min_element();
    let m = (cutoff / w).ceil() as i32 + 1;
    let cut2 = cutoff * cutoff;
    let mut out = Vec::new();
    let mut coincident = None;
    for i in 0..pos.len() {
        for j in i + 1..pos.len() {
            let d = pos[i] - pos[j];
            let base = cell.image_by_rounding(d).1;
            for kx in -m..=m {
                for ky in -m..=m {
                    let k = base + Image::new(kx, ky);
                    let d2 = (d - cell.lattice_vector(k)).length_squared();
                    if d2 < cut2 {
                        if d2 == 0.0 {
                            coincident = first_of(coincident, Some((i as u32, j as u32)));
                        }
                        out.push(FoundPair {
                            i: i as u32,
                            j: j as u32,
                            image: k,
                        });
                    }
                }
            }
        }
    }
    out.sort_unstable_by_key(|p| (p.i, p.j, p.image.x, p.image.y));
    Found {
        pairs: out,
        coincident,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The binned search finds exactly the pairs of the search over all
        /// images, in the same (i, j, k) order, in rectangular, sheared and
        /// tilted cells, with disks on and across the boundaries.
        #[test]
        fn binned_search_equals_all_images(
            lx in 7.5..30.0f64,
            aspect in 0.4..2.5f64,
            tilt_frac in -0.5..0.5f64,
            cutoff in 1.0..2.6f64,
            frac in prop::collection::vec((0.0..1.0f64, 0.0..1.0f64), 2..160),
        ) {
            let cell = Cell::new(lx, lx * aspect, tilt_frac * lx).unwrap();
            // Disks on the edges too (a fractional coordinate 0), wrapped as
            // the list keeps them.
            let pos: Vec<Vector> = frac
                .iter()
                .enumerate()
                .map(|(k, &(x, y))| {
                    let s = match k % 7 {
                        0 => Vector::new(0.0, y),
                        1 => Vector::new(x, 0.0),
                        _ => Vector::new(x, y),
                    };
                    cell.wrap(cell.to_cartesian(s)).0
                })
                .collect();
            // Only cells that the binned search handles (otherwise both
            // sides would be the all-images search).
            let w = cell.widths();
            prop_assume!(w.min_element() >= 3.0 * cutoff && cutoff < cell.rounding_range());
            prop_assert_eq!(find_pairs(&cell, &pos, cutoff), find_pairs_all_images(&cell, &pos, cutoff));
        }

        /// The grid never exceeds about four bins per disk (at least 3 × 3),
        /// its bins are never narrower than the cut-off, and it is left
        /// alone when it is small enough: a 1e15 cell with two disks used to
        /// ask for ~1e29 bins (an overflow).
        #[test]
        fn bin_counts_are_bounded_by_the_disks(
            log_wx in 0.0..15.0f64,
            log_wy in 0.0..15.0f64,
            cutoff in 0.5..3.0f64,
            n in 0usize..5000,
        ) {
            let w = Vector::new(10f64.powf(log_wx), 10f64.powf(log_wy));
            let nb = bin_counts(w, cutoff, n);
            let full = [(w.x / cutoff).floor(), (w.y / cutoff).floor()];
            let cap = (4 * n).max(9);
            if full[0] >= 3.0 && full[1] >= 3.0 {
                prop_assert!(nb[0] >= 3 && nb[1] >= 3, "{nb:?}");
                prop_assert!(nb[0] * nb[1] <= cap, "{nb:?} for {n} disks");
                prop_assert!(w.x / nb[0] as f64 >= cutoff && w.y / nb[1] as f64 >= cutoff);
                if full[0] * full[1] <= cap as f64 {
                    prop_assert_eq!(nb, [full[0] as usize, full[1] as usize]);
                }
            } else {
                prop_assert!(nb[0] < 3 || nb[1] < 3);
            }
        }

        /// The smallest binned case, three bins along each axis (each bin's
        /// neighbours across both edges are then the same two bins).
        #[test]
        fn three_bins_per_axis(frac in prop::collection::vec((0.0..1.0f64, 0.0..1.0f64), 2..120), tilt in -0.5..0.5f64) {
            let cutoff = 2.0;
            let cell = Cell::new(6.2, 6.4, tilt * 6.2).unwrap();
            let w = cell.widths();
            prop_assume!((w.x / cutoff).floor() == 3.0 && (w.y / cutoff).floor() == 3.0);
            let pos: Vec<Vector> = frac.iter().map(|&(x, y)| cell.to_cartesian(Vector::new(x, y))).collect();
            prop_assert_eq!(find_pairs(&cell, &pos, cutoff), find_pairs_all_images(&cell, &pos, cutoff));
        }
    }
}
