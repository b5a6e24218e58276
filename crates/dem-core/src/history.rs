//! The contact history: what the tangential springs remember from one
//! force evaluation to the next.
//!
//! - Per contact: the signed spring ξ and the unit normal n_prev at the last
//!   evaluation. While the list is unchanged they live in the pair records
//!   of the pair list (`pair_list::PairRecord`), beside the disk indices,
//!   because the force kernel streams them with the pairs; across a rebuild
//!   and in snapshots they are [`ContactHistory`] records keyed by
//!   (i, j, K) ([`CarriedHistory`] hands them to the new pairs).
//! - Per disk: the angle θ at the last evaluation ([`ReferenceAngles`]),
//!   from which the kernel takes the rotations Δθ of the spring increments.
//!
//! ## Invariants
//! - A contact has history exactly while its disks overlap: it is created
//!   with ξ = 0 at first overlap and deleted when the overlap ends.
//! - Keys are image-invariant, K = k + n_i − n_j ([`key_image`]) with k the
//!   pair's image label and n the disks' wrap counters, so the history
//!   survives rebuilds, wraps and Lees–Edwards flips.
//! - Stored history names disks i < j < N, with finite ξ, unit normals and
//!   no key twice ([`ContactHistory::validate`] checks what comes from
//!   outside).
//! - The reference angles are the disks' angles at the last evaluation (or
//!   at the construction of the system, before the first).

use serde::{Deserialize, Serialize};

use crate::error::CoreError;
use crate::math::{Image, Real, Vector};
use crate::particles::Particles;

/// The history of one touching contact, keyed independently of the list.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactHistory {
    /// First disk (i < j).
    pub i: u32,
    /// Second disk.
    pub j: u32,
    /// Image-invariant label K = k + n_i − n_j.
    pub key_image: Image,
    /// Signed tangential spring ξ.
    pub xi: Real,
    /// Unit normal at the last evaluation.
    pub n_prev: Vector,
    /// Rolling spring ξ_r (0 without rolling resistance). Left out of the
    /// serialised form, so that snapshots of runs without rolling keep
    /// their bytes; a snapshot stores the rolling springs apart.
    #[serde(skip)]
    pub xi_roll: Real,
}

impl ContactHistory {
    /// Checks a stored history against the disks it belongs to: for every
    /// entry i < j < `particles.len()`, ξ finite, n_prev finite with
    /// | |n_prev|² − 1 | ≤ 1e-6, |K| ≤ [`Particles::MAX_IMAGE`] per
    /// component, and no (i, j, K) twice. The first violation is a
    /// [`CoreError::InvalidHistory`] naming the entry.
    ///
    /// ```
    /// use dem_core::{ContactHistory, CoreError, Image, Particles, Vector};
    /// let p = Particles::new(vec![Vector::ZERO, Vector::X], vec![1.0, 1.0]).unwrap();
    /// let h = ContactHistory { i: 0, j: 1, key_image: Image::ZERO, xi: 0.1, n_prev: Vector::X, xi_roll: 0.0 };
    /// assert!(ContactHistory::validate(&[h], &p).is_ok());
    /// let bad = ContactHistory { j: 7, ..h };
    /// assert!(matches!(
    ///     ContactHistory::validate(&[h, bad], &p),
    ///     Err(CoreError::InvalidHistory { index: 1, .. })
    /// ));
    /// ```
    pub fn validate(history: &[ContactHistory], particles: &Particles) -> Result<(), CoreError> {
        let n = particles.len();
        let bad = |index: usize, h: &ContactHistory, reason: String| CoreError::InvalidHistory {
            index,
            i: h.i,
            j: h.j,
            reason,
        };
        for (index, h) in history.iter().enumerate() {
            if h.i >= h.j {
                return Err(bad(index, h, "needs i < j".into()));
            }
            if h.j as usize >= n {
                return Err(bad(
                    index,
                    h,
                    format!("disk index out of range for {n} disks"),
                ));
            }
            let k = h.key_image;
            if k.x.unsigned_abs() > Particles::MAX_IMAGE.unsigned_abs()
                || k.y.unsigned_abs() > Particles::MAX_IMAGE.unsigned_abs()
            {
                return Err(bad(
                    index,
                    h,
                    format!("image label ({}, {}) is beyond ±2^28", k.x, k.y),
                ));
            }
            if !h.xi.is_finite() {
                return Err(bad(index, h, format!("spring xi = {} is not finite", h.xi)));
            }
            if !h.xi_roll.is_finite() {
                return Err(bad(
                    index,
                    h,
                    format!("rolling spring xi_roll = {} is not finite", h.xi_roll),
                ));
            }
            let norm2 = h.n_prev.length_squared();
            if !(h.n_prev.is_finite() && (norm2 - 1.0).abs() <= 1e-6) {
                return Err(bad(
                    index,
                    h,
                    format!(
                        "normal ({}, {}) is not a unit vector",
                        h.n_prev.x, h.n_prev.y
                    ),
                ));
            }
        }
        let mut keys: Vec<(u32, u32, i32, i32, usize)> = history
            .iter()
            .enumerate()
            .map(|(index, h)| (h.i, h.j, h.key_image.x, h.key_image.y, index))
            .collect();
        keys.sort_unstable();
        for w in keys.windows(2) {
            if (w[0].0, w[0].1, w[0].2, w[0].3) == (w[1].0, w[1].1, w[1].2, w[1].3) {
                let index = w[0].4.max(w[1].4);
                return Err(bad(
                    index,
                    &history[index],
                    format!("the same contact as entry {}", w[0].4.min(w[1].4)),
                ));
            }
        }
        Ok(())
    }
}

/// The image-invariant key K = k + n_i − n_j of a pair with image label k
/// between disks with wrap counters n_i and n_j.
#[inline]
pub(crate) fn key_image(k: Image, n_i: Image, n_j: Image) -> Image {
    k + n_i - n_j
}

/// The image label k = K − n_i + n_j of the pair with key K between disks
/// with wrap counters n_i and n_j (the inverse of [`key_image`]).
#[inline]
pub(crate) fn image_of_key(key: Image, n_i: Image, n_j: Image) -> Image {
    key - n_i + n_j
}

/// The history of the touching contacts of a list about to be rebuilt,
/// sorted by key (i, j, K), handed to the new pairs by a sorted merge: the
/// new pairs come sorted by (i, j, k), hence by key, so each lookup only
/// moves forward.
pub(crate) struct CarriedHistory {
    entries: Vec<ContactHistory>,
    next: usize,
}

impl CarriedHistory {
    /// The history `entries`, in any order.
    pub(crate) fn new(mut entries: Vec<ContactHistory>) -> CarriedHistory {
        // The list is made of sorted runs, which the stable sort merges in
        // linear time.
        entries.sort_by_key(sort_key);
        CarriedHistory { entries, next: 0 }
    }

    /// The history of contact (i, j, K), if it has one. Keys must be asked
    /// for in increasing (i, j, K.x, K.y) order.
    #[inline]
    pub(crate) fn take(&mut self, i: u32, j: u32, key: Image) -> Option<ContactHistory> {
        let wanted = (i, j, key.x, key.y);
        while self.next < self.entries.len() && sort_key(&self.entries[self.next]) < wanted {
            self.next += 1;
        }
        let h = *self.entries.get(self.next)?;
        if sort_key(&h) == wanted {
            self.next += 1;
            Some(h)
        } else {
            None
        }
    }
}

/// The order of history keys: (i, j, K.x, K.y).
fn sort_key(h: &ContactHistory) -> (u32, u32, i32, i32) {
    (h.i, h.j, h.key_image.x, h.key_image.y)
}

/// θ of every disk at the last force evaluation: the reference of the
/// rotations Δθ_i that enter the spring increments. The force kernel's
/// packing pass reads Δθ = θ − θ_ref and sets θ_ref ← θ in one go.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub(crate) struct ReferenceAngles(Vec<Real>);

impl ReferenceAngles {
    /// Whether there is a reference for each of `n` disks.
    pub(crate) fn is_for(&self, n: usize) -> bool {
        self.0.len() == n
    }

    /// Takes `angles` as the reference (no rotation since then).
    pub(crate) fn set(&mut self, angles: &[Real]) {
        self.0 = angles.to_vec();
    }

    /// The references, for the packing pass to read and update.
    pub(crate) fn as_mut_slice(&mut self) -> &mut [Real] {
        &mut self.0
    }
}
