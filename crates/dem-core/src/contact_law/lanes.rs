//! The contact law on four contacts at once: the equations of
//! `equations.rs` with `wide::f64x4` as their [`Num`], one contact per
//! lane. Each lane runs the scalar law's IEEE operations in its order
//! (branches become blends), so the force kernel's lanes give the scalar
//! law's bits; `tests/kernel_vs_scalar_law.rs` checks it.

use wide::{CmpGt, CmpLe, CmpLt, f64x4};

use super::equations::Num;
use crate::math::Real;

impl Num for f64x4 {
    /// All bits set in the lanes where a comparison holds.
    type Mask = f64x4;
    const ZERO: f64x4 = f64x4::ZERO;

    #[inline(always)]
    fn splat(x: Real) -> f64x4 {
        f64x4::splat(x)
    }

    #[inline(always)]
    fn abs(self) -> f64x4 {
        f64x4::abs(self)
    }

    #[inline(always)]
    fn sqrt(self) -> f64x4 {
        f64x4::sqrt(self)
    }

    #[inline(always)]
    fn max(self, other: f64x4) -> f64x4 {
        f64x4::max(self, other)
    }

    #[inline(always)]
    fn copysign(self, sign: f64x4) -> f64x4 {
        f64x4::copysign(self, sign)
    }

    #[inline(always)]
    fn less_than(self, other: f64x4) -> f64x4 {
        self.cmp_lt(other)
    }

    #[inline(always)]
    fn greater_than(self, other: f64x4) -> f64x4 {
        self.cmp_gt(other)
    }

    #[inline(always)]
    fn at_most(self, other: f64x4) -> f64x4 {
        self.cmp_le(other)
    }

    #[inline(always)]
    fn select_or(mask: f64x4, if_true: f64x4, if_false: impl FnOnce() -> f64x4) -> f64x4 {
        mask.blend(if_true, if_false())
    }

    /// The lanes outside `keep` one by one (the large turns atan2 is for
    /// are rare: usually no lane needs it).
    #[inline(always)]
    fn or_atan2(self, keep: f64x4, s: f64x4, c: f64x4) -> f64x4 {
        if keep.all() {
            return self;
        }
        let (sa, ca, ok) = (s.to_array(), c.to_array(), keep.to_array());
        let mut a = self.to_array();
        for l in 0..4 {
            if ok[l].to_bits() == 0 {
                a[l] = sa[l].atan2(ca[l]);
            }
        }
        f64x4::new(a)
    }
}
