//! A lane type: the numbers one step of arithmetic works on at once. `f64` is one lane;
//! a lane type of several (the batch's x86 registers, four or eight `f64`) does every
//! operation in each lane as `f64` does it, so code written once over [`Lane`] gives each
//! lane exactly the bits the `f64` version gives.
//!
//! Every operation here is an IEEE 754 basic operation (correctly rounded: add, sub,
//! mul, div, sqrt, fused multiply-add) or exact (abs, min, max, floor, compares,
//! selects, bit moves), so its result is the same on every machine. The operations that
//! follow from others (`gt` from `lt`, `abs` from `copysign`, `any` from `bits`, ...)
//! are written once here, for every lane type.

use core::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// One or more `f64` lanes with element-wise IEEE arithmetic.
pub trait Lane:
    Copy
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// One boolean per lane: the result of a comparison.
    type Mask: Copy + BitAnd<Output = Self::Mask> + BitOr<Output = Self::Mask> + Not<Output = Self::Mask>;
    /// How many lanes.
    const WIDTH: usize;
    /// Every lane `v`.
    fn splat(v: f64) -> Self;
    /// Lane `i` is `f(i)`.
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self;
    /// Lane `i` (`i < WIDTH`; lane 0 for `f64`).
    fn lane(self, i: usize) -> f64;
    /// Sets lane `i` to `v` (`i < WIDTH`).
    fn set_lane(&mut self, i: usize, v: f64);
    /// `self * a + b` with one rounding (IEEE fusedMultiplyAdd, [`f64::mul_add`]).
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// `|self|`: the sign bit cleared, as [`f64::abs`] does (a NaN's too).
    #[inline(always)]
    fn abs(self) -> Self {
        self.copysign(Self::splat(0.0))
    }
    /// The smaller; a NaN lane gives the other operand ([`f64::min`]). Of `0` and `-0`
    /// either may come back (as from `f64::min`, which the compiler may fold or not),
    /// so the step uses it only where the sign of a zero cannot matter.
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        Self::select(self.lt(o) | o.is_nan(), self, o)
    }
    /// The larger; a NaN lane gives the other operand ([`f64::max`]); of `0` and `-0`,
    /// either (see [`Lane::min`]).
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        Self::select(o.lt(self) | o.is_nan(), self, o)
    }
    /// The largest integer not above.
    fn floor(self) -> Self;
    /// The correctly rounded square root.
    fn sqrt(self) -> Self;
    /// The magnitude of `self` with the sign bit of `sign`.
    fn copysign(self, sign: Self) -> Self;
    /// `self < o` (false where either is NaN).
    fn lt(self, o: Self) -> Self::Mask;
    /// `self <= o`.
    fn le(self, o: Self) -> Self::Mask;
    /// `self > o`.
    #[inline(always)]
    fn gt(self, o: Self) -> Self::Mask {
        o.lt(self)
    }
    /// `self >= o`.
    #[inline(always)]
    fn ge(self, o: Self) -> Self::Mask {
        o.le(self)
    }
    /// `self == o` (`-0 == 0`; NaN equals nothing).
    fn eq(self, o: Self) -> Self::Mask;
    /// Neither infinite nor NaN.
    #[inline(always)]
    fn is_finite(self) -> Self::Mask {
        self.abs().lt(Self::splat(f64::INFINITY))
    }
    /// NaN.
    #[inline(always)]
    fn is_nan(self) -> Self::Mask {
        !self.eq(self)
    }
    /// The sign bit is set (true for -0 and negative NaNs).
    #[inline(always)]
    fn is_sign_negative(self) -> Self::Mask {
        // 1 with the sign bit of `self`: -1 exactly where that bit is set.
        Self::splat(1.0).copysign(self).lt(Self::splat(0.0))
    }
    /// `a` in the lanes where `m` holds, `b` elsewhere.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// The lanes of `m` as bits: bit `i` set where lane `i` holds.
    fn bits(m: Self::Mask) -> u64;
    /// Some lane of `m` holds.
    #[inline(always)]
    fn any(m: Self::Mask) -> bool {
        Self::bits(m) != 0
    }
    /// Every lane of `m` holds.
    #[inline(always)]
    fn all(m: Self::Mask) -> bool {
        Self::bits(m) == (1 << Self::WIDTH) - 1
    }
    /// Lane `i` of `m`.
    #[inline(always)]
    fn mask_lane(m: Self::Mask, i: usize) -> bool {
        Self::bits(m) >> i & 1 != 0
    }
    /// `2^k` for integer-valued lanes `k` in `[-1022, 1023]` (built from the exponent
    /// field; other `k` give unspecified finite or infinite values, never a trap).
    fn exp2i(k: Self) -> Self;
    /// `(m, e)` with `self = m * 2^e`, `1 <= m < 2`, `e` an integer, for positive normal
    /// lanes (the exponent field and the significand; other lanes give unspecified
    /// values).
    fn split_exponent(self) -> (Self, Self);
}

/// `2^52`: adding it to an integer-valued `0 <= v < 2^52` puts `v` in the low bits.
const TWO_52: f64 = 4_503_599_627_370_496.0;
/// The exponent bias of `f64`.
const BIAS: f64 = 1023.0;
const SIGNIFICAND: u64 = (1 << 52) - 1;

/// `f64`'s own methods, each the [`Lane`] operation of the same name.
macro_rules! own {
    ($($f:ident($($a:ident),*) -> $r:ty),* $(,)?) => {$(
        #[inline(always)]
        fn $f(self $(, $a: Self)*) -> $r {
            f64::$f(self $(, $a)*)
        }
    )*};
}

/// `f64`'s comparison operators, each the [`Lane`] operation of the same name.
macro_rules! compare {
    ($($f:ident $op:tt),*) => {$(
        #[inline(always)]
        fn $f(self, o: Self) -> bool {
            self $op o
        }
    )*};
}

impl Lane for f64 {
    type Mask = bool;
    const WIDTH: usize = 1;

    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        f(0)
    }
    #[inline(always)]
    fn lane(self, _i: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn set_lane(&mut self, _i: usize, v: f64) {
        *self = v;
    }
    own!(
        mul_add(a, b) -> f64, abs() -> f64, min(o) -> f64, max(o) -> f64, floor() -> f64,
        sqrt() -> f64, copysign(sign) -> f64, is_finite() -> bool, is_nan() -> bool,
        is_sign_negative() -> bool,
    );
    compare!(lt <, le <=, gt >, ge >=, eq ==);
    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m { a } else { b }
    }
    #[inline(always)]
    fn bits(m: bool) -> u64 {
        u64::from(m)
    }
    #[inline(always)]
    fn exp2i(k: Self) -> Self {
        // k + 1023 lands in the low bits of 2^52 + k + 1023; shifted into the exponent field.
        f64::from_bits((k + (TWO_52 + BIAS)).to_bits() << 52)
    }
    #[inline(always)]
    fn split_exponent(self) -> (Self, Self) {
        let bits = self.to_bits();
        let m = f64::from_bits((bits & SIGNIFICAND) | 1.0f64.to_bits());
        // The biased exponent as the low bits of 2^52 + field: exact, no integer conversion.
        let e = f64::from_bits(TWO_52.to_bits() | (bits >> 52 & 0x7ff)) - (TWO_52 + BIAS);
        (m, e)
    }
}

/// A struct of one lane value per field, with its three moves between a group of lanes
/// and one lane: `splat` (every lane the given one), `put` (lane `i` set to the given
/// one) and `get` (lane `i` out).
macro_rules! per_lane {
    ($(#[$m:meta])* $vis:vis struct $name:ident { $($(#[$fm:meta])* $field:ident),* $(,)? }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq)]
        $vis struct $name<L = f64> { $($(#[$fm])* pub $field: L),* }
        impl<L: $crate::lane::Lane> $name<L> {
            /// Every lane the given one's.
            #[inline(always)]
            pub fn splat(one: &$name<f64>) -> Self { Self { $($field: L::splat(one.$field)),* } }
            /// Lane `i` set to the given one's.
            #[inline(always)]
            pub fn put(&mut self, i: usize, one: &$name<f64>) { $(self.$field.set_lane(i, one.$field);)* }
            /// Lane `i`'s.
            #[inline(always)]
            pub fn get(&self, i: usize) -> $name<f64> { $name { $($field: self.$field.lane(i)),* } }
            /// `a`'s lanes where `m` holds, `b`'s elsewhere.
            #[inline(always)]
            pub fn select(m: L::Mask, a: &Self, b: &Self) -> Self { Self { $($field: L::select(m, a.$field, b.$field)),* } }
        }
    };
}
pub(crate) use per_lane;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp2i_builds_every_normal_power_of_two() {
        for k in -1022..=1023 {
            assert_eq!(<f64 as Lane>::exp2i(f64::from(k)), 2f64.powi(k), "2^{k}");
        }
    }

    #[test]
    fn split_exponent_gives_significand_and_exponent() {
        for x in [1.0, 1.5, 2.0, 3.0, 0.1, f64::MIN_POSITIVE, f64::MAX, 1e-300, 12345.678] {
            let (m, e) = Lane::split_exponent(x);
            assert!((1.0..2.0).contains(&m), "{x}: m = {m}");
            assert_eq!(m * 2f64.powf(e), x, "{x} = {m} * 2^{e}");
        }
    }
}
