//! Moving bits between records and SIMD lanes, for the force kernel.
//!
//! The contact law works on four contacts at once, one per lane of an
//! `f64x4`. Its inputs sit in records of four `f64` (a disk's
//! (x, y, v_x, v_y) and (R, ω, Δθ, 0), a pair's (i | j, n_x, n_y, ξ)), so
//! four records are a 4 × 4 block whose columns are the lanes wanted. With
//! AVX the block is loaded as four vectors and transposed in registers
//! (eight shuffles), instead of gathering every field lane by lane (four
//! loads and three inserts per field). The kernel's first pass also moves
//! the touching pairs of four to the front of a vector ([`compress`]) to
//! store them compacted.
//!
//! ## Invariant
//! Everything here only moves bits (or, without AVX, does the scalar
//! operations on whole rows), so every build gives the same numbers; the
//! tests below compare each build's form with the portable one.

use wide::f64x4;

use crate::math::Real;

/// The columns of the 4 × 4 block whose rows are `rows`: lane l of output k
/// is `rows[l][k]`, bit for bit.
#[inline(always)]
pub(crate) fn transpose(rows: [[Real; 4]; 4]) -> [f64x4; 4] {
    #[cfg(target_feature = "avx")]
    {
        transpose_avx(rows)
    }
    #[cfg(not(target_feature = "avx"))]
    {
        transpose_lanes(rows)
    }
}

/// [`transpose`] with two unpacks and a 128-bit permute per output.
#[cfg(target_feature = "avx")]
#[inline(always)]
fn transpose_avx(rows: [[Real; 4]; 4]) -> [f64x4; 4] {
    use safe_arch::{m256d, permute2z_m256d, unpack_hi_m256d, unpack_lo_m256d};
    let r = rows.map(m256d::from_array);
    // unpack_lo(a, b) = (a0, b0, a2, b2), unpack_hi(a, b) = (a1, b1, a3, b3).
    let (t0, t2) = (unpack_lo_m256d(r[0], r[1]), unpack_lo_m256d(r[2], r[3]));
    let (t1, t3) = (unpack_hi_m256d(r[0], r[1]), unpack_hi_m256d(r[2], r[3]));
    // permute2z::<0x20>(a, b) = (a.lo, b.lo), ::<0x31>(a, b) = (a.hi, b.hi).
    [
        permute2z_m256d::<0x20>(t0, t2),
        permute2z_m256d::<0x20>(t1, t3),
        permute2z_m256d::<0x31>(t0, t2),
        permute2z_m256d::<0x31>(t1, t3),
    ]
    .map(|m| f64x4::new(m.to_array()))
}

/// [`transpose`] field by field (the portable way).
#[cfg_attr(target_feature = "avx", allow(dead_code))]
#[inline(always)]
fn transpose_lanes(rows: [[Real; 4]; 4]) -> [f64x4; 4] {
    std::array::from_fn(|k| f64x4::new(std::array::from_fn(|l| rows[l][k])))
}

/// `x` in the lanes whose `mask` has its sign bit set, +0 in the others.
#[inline(always)]
pub(crate) fn select_signed(mask: f64x4, x: f64x4) -> f64x4 {
    #[cfg(target_feature = "avx")]
    {
        use safe_arch::{blend_varying_m256d, m256d};
        let [zero, x, mask] = [f64x4::ZERO, x, mask].map(|v| m256d::from_array(v.to_array()));
        f64x4::new(blend_varying_m256d(zero, x, mask).to_array())
    }
    #[cfg(not(target_feature = "avx"))]
    {
        select_signed_lanes(mask, x)
    }
}

/// [`select_signed`] with the sign bit widened into a full-width mask.
#[cfg_attr(target_feature = "avx", allow(dead_code))]
#[inline(always)]
fn select_signed_lanes(mask: f64x4, x: f64x4) -> f64x4 {
    let full = mask
        .to_array()
        .map(|m| Real::from_bits(((m.to_bits() as i64) >> 63) as u64));
    f64x4::new(full).blend(x, f64x4::ZERO)
}

/// For each 4-bit mask, the lanes whose bit is set, in order, then the
/// others.
const COMPRESS_LANES: [[u32; 4]; 16] = {
    let mut table = [[0u32; 4]; 16];
    let mut mask = 0;
    while mask < 16 {
        let mut n = 0;
        let mut kept = 1;
        while kept >= 0 {
            let mut l = 0;
            while l < 4 {
                if (mask >> l & 1) as i32 == kept {
                    table[mask][n] = l as u32;
                    n += 1;
                }
                l += 1;
            }
            kept -= 1;
        }
        mask += 1;
    }
    table
};

/// The lane numbers that [`compress`] moves to the front for `mask` (bit l
/// set: lane l kept; only the low four bits count), in order, followed by
/// the other lanes in order.
#[inline(always)]
pub(crate) fn compress_lanes(mask: usize) -> [u32; 4] {
    COMPRESS_LANES[mask & 15]
}

/// `x` with its lanes in the order of [`compress_lanes`]: the kept lanes
/// first, bit for bit. With AVX2 one `vpermps` (each f64 lane moved as two
/// 32-bit halves), instead of a store and four scalar reloads.
#[inline(always)]
pub(crate) fn compress(x: f64x4, mask: usize) -> f64x4 {
    #[cfg(target_feature = "avx2")]
    {
        compress_avx2(x, mask)
    }
    #[cfg(not(target_feature = "avx2"))]
    {
        compress_lanes_of(x, mask)
    }
}

/// [`compress`] as a permutation of the eight 32-bit halves.
#[cfg(target_feature = "avx2")]
#[inline(always)]
fn compress_avx2(x: f64x4, mask: usize) -> f64x4 {
    use safe_arch::{
        cast_to_m256_from_m256d, cast_to_m256d_from_m256, m256d, m256i, shuffle_av_i32_all_m256,
    };
    const HALVES: [[i32; 8]; 16] = {
        let mut table = [[0i32; 8]; 16];
        let mut mask = 0;
        while mask < 16 {
            let mut l = 0;
            while l < 4 {
                let from = 2 * COMPRESS_LANES[mask][l] as i32;
                table[mask][2 * l] = from;
                table[mask][2 * l + 1] = from + 1;
                l += 1;
            }
            mask += 1;
        }
        table
    };
    let v = cast_to_m256_from_m256d(m256d::from_array(x.to_array()));
    let halves = m256i::from(HALVES[mask & 15]);
    f64x4::new(cast_to_m256d_from_m256(shuffle_av_i32_all_m256(v, halves)).to_array())
}

/// [`compress`] lane by lane (the portable way).
#[cfg_attr(target_feature = "avx2", allow(dead_code))]
#[inline(always)]
fn compress_lanes_of(x: f64x4, mask: usize) -> f64x4 {
    let a = x.to_array();
    f64x4::new(compress_lanes(mask).map(|l| a[l as usize]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn bits(v: f64x4) -> [u64; 4] {
        v.to_array().map(f64::to_bits)
    }

    proptest! {
        /// Any bit patterns (NaN payloads and subnormals too: a pair's first
        /// lane holds two indices) come out of the transpose unchanged, and
        /// the build's transpose equals the portable one.
        #[test]
        fn transpose_moves_every_bit(raw in prop::array::uniform4(prop::array::uniform4(any::<u64>()))) {
            let rows = raw.map(|r| r.map(f64::from_bits));
            let cols = transpose(rows);
            for k in 0..4 {
                for l in 0..4 {
                    prop_assert_eq!(bits(cols[k])[l], raw[l][k]);
                }
            }
            prop_assert_eq!(cols.map(bits), transpose_lanes(rows).map(bits));
        }

        /// The compressed vector holds the kept lanes first, in order, then
        /// the others, bit for bit, and the build's permute equals the
        /// portable one; every mask gives a permutation of the lanes.
        #[test]
        fn compress_keeps_the_masked_lanes_in_order(raw in prop::array::uniform4(any::<u64>()), mask in any::<usize>()) {
            let x = f64x4::new(raw.map(f64::from_bits));
            let kept: Vec<u64> = (0..4).filter(|l| mask >> l & 1 == 1).map(|l| raw[l]).collect();
            let others: Vec<u64> = (0..4).filter(|l| mask >> l & 1 == 0).map(|l| raw[l]).collect();
            let expect = [kept, others].concat();
            prop_assert_eq!(bits(compress(x, mask)).to_vec(), expect.clone());
            prop_assert_eq!(bits(compress_lanes_of(x, mask)).to_vec(), expect);
            let mut lanes = compress_lanes(mask);
            lanes.sort_unstable();
            prop_assert_eq!(lanes, [0, 1, 2, 3]);
        }

        /// The select keeps x exactly where the sign bit is set and gives +0
        /// elsewhere, whatever the other bits of the mask.
        #[test]
        fn select_follows_the_sign_bit(m in prop::array::uniform4(any::<u64>()), x in prop::array::uniform4(-1e3..1e3f64)) {
            let mask = f64x4::new(m.map(f64::from_bits));
            let expect: [u64; 4] = std::array::from_fn(|l| if m[l] >> 63 == 1 { x[l].to_bits() } else { 0 });
            prop_assert_eq!(bits(select_signed(mask, f64x4::new(x))), expect);
            prop_assert_eq!(bits(select_signed_lanes(mask, f64x4::new(x))), expect);
        }
    }
}
