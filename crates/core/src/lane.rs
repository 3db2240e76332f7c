//! A lane type: the numbers one step of arithmetic works on at once. `f64` is one lane;
//! [`F64s<N>`] holds `N` lanes and does every operation lane by lane, so code written
//! once over [`Lane`] gives each lane exactly the bits the `f64` version gives.
//!
//! Every operation here is an IEEE 754 basic operation (correctly rounded: add, sub,
//! mul, div, sqrt, fused multiply-add) or exact (abs, min, max, floor, compares,
//! selects, bit moves), so its result is the same on every machine. [`F64s`] is plain
//! arrays and element-wise loops, portable: inside a function compiled with
//! `#[target_feature(enable = "avx2,fma")]` (or AVX-512) LLVM turns the loops into
//! vector instructions, but keeps many values in memory between them; elsewhere it is
//! correct and scalar. A lane type may also be a machine's vector register itself (the
//! batch's x86 lanes are), as long as every operation gives `f64`'s bits in each lane.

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
    /// `|self|`.
    fn abs(self) -> Self;
    /// The smaller; a NaN lane gives the other operand ([`f64::min`]). Of `0` and `-0`
    /// either may come back (as from `f64::min`, which the compiler may fold or not),
    /// so the step uses it only where the sign of a zero cannot matter.
    fn min(self, o: Self) -> Self;
    /// The larger; a NaN lane gives the other operand ([`f64::max`]); of `0` and `-0`,
    /// either (see [`Lane::min`]).
    fn max(self, o: Self) -> Self;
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
    fn gt(self, o: Self) -> Self::Mask;
    /// `self >= o`.
    fn ge(self, o: Self) -> Self::Mask;
    /// `self == o` (`-0 == 0`; NaN equals nothing).
    fn eq(self, o: Self) -> Self::Mask;
    /// Neither infinite nor NaN.
    fn is_finite(self) -> Self::Mask;
    /// NaN.
    fn is_nan(self) -> Self::Mask;
    /// The sign bit is set (true for -0 and negative NaNs).
    fn is_sign_negative(self) -> Self::Mask;
    /// `a` in the lanes where `m` holds, `b` elsewhere.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Some lane of `m` holds.
    fn any(m: Self::Mask) -> bool;
    /// Every lane of `m` holds.
    fn all(m: Self::Mask) -> bool;
    /// Lane `i` of `m`.
    fn mask_lane(m: Self::Mask, i: usize) -> bool;
    /// The lanes of `m` as bits: bit `i` set where lane `i` holds.
    fn bits(m: Self::Mask) -> u64;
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

#[inline(always)]
fn exp2i_one(k: f64) -> f64 {
    // k + 1023 lands in the low bits of 2^52 + k + 1023; shifted into the exponent field.
    f64::from_bits((k + (TWO_52 + BIAS)).to_bits() << 52)
}

#[inline(always)]
fn split_exponent_one(x: f64) -> (f64, f64) {
    let bits = x.to_bits();
    let m = f64::from_bits((bits & SIGNIFICAND) | 1.0f64.to_bits());
    // The biased exponent as the low bits of 2^52 + field: exact, no integer conversion.
    let e = f64::from_bits(TWO_52.to_bits() | (bits >> 52 & 0x7ff)) - (TWO_52 + BIAS);
    (m, e)
}

/// The element-wise operations of [`Lane`], each `f64`'s method of the same name in
/// every lane: listed once, for the one lane (`one`) and for [`F64s`] (`many`).
macro_rules! element_wise {
    ($how:ident) => {
        element_wise!(@unary $how: abs floor sqrt);
        element_wise!(@binary $how: min max copysign);
        element_wise!(@test $how: is_finite is_nan is_sign_negative);
        element_wise!(@compare $how: lt <, le <=, gt >, ge >=, eq ==);
    };
    (@unary $how:ident: $($f:ident)*) => {
        $(#[inline(always)]
        fn $f(self) -> Self { element_wise!(@map $how self, f64::$f) })*
    };
    (@binary $how:ident: $($f:ident)*) => {
        $(#[inline(always)]
        fn $f(self, o: Self) -> Self { element_wise!(@zip $how self, o, f64::$f) })*
    };
    (@test $how:ident: $($f:ident)*) => {
        $(#[inline(always)]
        fn $f(self) -> Self::Mask { element_wise!(@test_one $how self, f64::$f) })*
    };
    (@compare $how:ident: $($f:ident $op:tt),*) => {
        $(#[inline(always)]
        fn $f(self, o: Self) -> Self::Mask { element_wise!(@compare_two $how self, o, $op) })*
    };
    (@map one $x:ident, $f:expr) => { $f($x) };
    (@map many $x:ident, $f:expr) => { $x.map($f) };
    (@zip one $x:ident, $o:ident, $f:expr) => { $f($x, $o) };
    (@zip many $x:ident, $o:ident, $f:expr) => { $x.zip($o, $f) };
    (@test_one one $x:ident, $f:expr) => { $f($x) };
    (@test_one many $x:ident, $f:expr) => { $x.test_one($f) };
    (@compare_two one $x:ident, $o:ident, $op:tt) => { $x $op $o };
    (@compare_two many $x:ident, $o:ident, $op:tt) => { $x.test($o, |a, b| a $op b) };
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
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f64::mul_add(self, a, b)
    }
    element_wise!(one);

    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m { a } else { b }
    }
    #[inline(always)]
    fn any(m: bool) -> bool {
        m
    }
    #[inline(always)]
    fn all(m: bool) -> bool {
        m
    }
    #[inline(always)]
    fn mask_lane(m: bool, _i: usize) -> bool {
        m
    }
    #[inline(always)]
    fn bits(m: bool) -> u64 {
        u64::from(m)
    }
    #[inline(always)]
    fn exp2i(k: Self) -> Self {
        exp2i_one(k)
    }
    #[inline(always)]
    fn split_exponent(self) -> (Self, Self) {
        split_exponent_one(self)
    }
}

/// `N` lanes of `f64`, every operation element-wise.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(transparent)]
pub struct F64s<const N: usize>(pub [f64; N]);

/// Four lanes: one AVX2 register.
pub type F64x4 = F64s<4>;
/// Eight lanes: one AVX-512 register, two AVX2 registers.
pub type F64x8 = F64s<8>;

/// One boolean per lane of an [`F64s<N>`], as the 64 bits of its lane: all ones for
/// true, zeros for false (the form a vector compare gives, so masks stay in vector
/// registers). Made only by the compares and the mask operations, which keep every
/// lane all ones or zeros, as the bit selects need.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(transparent)]
pub struct Mask<const N: usize>([u64; N]);

/// A lane's mask bits for `b`.
#[inline(always)]
const fn bits_of(b: bool) -> u64 {
    0u64.wrapping_sub(b as u64)
}

impl<const N: usize> F64s<N> {
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        Self(core::array::from_fn(|i| f(self.0[i])))
    }
    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        Self(core::array::from_fn(|i| f(self.0[i], o.0[i])))
    }
    #[inline(always)]
    fn test(self, o: Self, f: impl Fn(f64, f64) -> bool) -> Mask<N> {
        Mask(core::array::from_fn(|i| bits_of(f(self.0[i], o.0[i]))))
    }
    #[inline(always)]
    fn test_one(self, f: impl Fn(f64) -> bool) -> Mask<N> {
        Mask(core::array::from_fn(|i| bits_of(f(self.0[i]))))
    }
}

macro_rules! binary_op {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const N: usize> $trait for F64s<N> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, o: Self) -> Self {
                self.zip(o, |a, b| a $op b)
            }
        }
    };
}
binary_op!(Add, add, +);
binary_op!(Sub, sub, -);
binary_op!(Mul, mul, *);
binary_op!(Div, div, /);

impl<const N: usize> Neg for F64s<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}

impl<const N: usize> BitAnd for Mask<N> {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, o: Self) -> Self {
        Self(core::array::from_fn(|i| self.0[i] & o.0[i]))
    }
}

impl<const N: usize> BitOr for Mask<N> {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, o: Self) -> Self {
        Self(core::array::from_fn(|i| self.0[i] | o.0[i]))
    }
}

impl<const N: usize> Not for Mask<N> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        Self(self.0.map(|b| !b))
    }
}

impl<const N: usize> Lane for F64s<N> {
    type Mask = Mask<N>;
    const WIDTH: usize = N;

    #[inline(always)]
    fn splat(v: f64) -> Self {
        Self([v; N])
    }
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        Self(core::array::from_fn(f))
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        self.0[i]
    }
    #[inline(always)]
    fn set_lane(&mut self, i: usize, v: f64) {
        self.0[i] = v;
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        Self(core::array::from_fn(|i| self.0[i].mul_add(a.0[i], b.0[i])))
    }
    element_wise!(many);

    #[inline(always)]
    fn select(m: Mask<N>, a: Self, b: Self) -> Self {
        Self(core::array::from_fn(|i| {
            f64::from_bits((a.0[i].to_bits() & m.0[i]) | (b.0[i].to_bits() & !m.0[i]))
        }))
    }
    #[inline(always)]
    fn any(m: Mask<N>) -> bool {
        m.0.iter().fold(0, |acc, &b| acc | b) != 0
    }
    #[inline(always)]
    fn all(m: Mask<N>) -> bool {
        m.0.iter().fold(!0, |acc, &b| acc & b) != 0
    }
    #[inline(always)]
    fn mask_lane(m: Mask<N>, i: usize) -> bool {
        m.0[i] != 0
    }
    #[inline(always)]
    fn bits(m: Mask<N>) -> u64 {
        m.0.iter().enumerate().fold(0, |acc, (i, &b)| acc | (b & 1) << i)
    }
    #[inline(always)]
    fn exp2i(k: Self) -> Self {
        k.map(exp2i_one)
    }
    #[inline(always)]
    fn split_exponent(self) -> (Self, Self) {
        let mut m = self;
        let mut e = self;
        for i in 0..N {
            (m.0[i], e.0[i]) = split_exponent_one(self.0[i]);
        }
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

    #[test]
    fn every_element_wise_operation_is_f64s_own_in_every_lane() {
        // Pairs that are equal (0 and -0 among them), ordered either way, or with NaN.
        let xs = [-2.5, -0.0, 0.0, 0.5, 1.5, 2.5, f64::INFINITY, f64::NAN];
        let ys = [f64::NAN, f64::INFINITY, -0.0, 0.5, 0.5, -3.0, -0.0, -2.5];
        let (a, b) = (F64x8::from_fn(|i| xs[i]), F64x8::from_fn(|i| ys[i]));
        let one = |v: f64| v.to_bits();
        for i in 0..8 {
            let (x, y) = (xs[i], ys[i]);
            let values: [(&str, F64x8, f64, f64); 6] = [
                ("abs", a.abs(), Lane::abs(x), x.abs()),
                ("floor", a.floor(), Lane::floor(x), x.floor()),
                ("sqrt", a.sqrt(), Lane::sqrt(x), x.sqrt()),
                ("min", a.min(b), Lane::min(x, y), x.min(y)),
                ("max", a.max(b), Lane::max(x, y), x.max(y)),
                ("copysign", a.copysign(b), Lane::copysign(x, y), x.copysign(y)),
            ];
            for (name, lanes, lane, own) in values {
                // Of 0 and -0, min and max may give either sign: the value is what counts.
                let tie = matches!(name, "min" | "max") && x == 0.0 && y == 0.0;
                let one = |v: f64| if tie { v.abs().to_bits() } else { one(v) };
                assert_eq!(
                    (one(lanes.lane(i)), one(lane)),
                    (one(own), one(own)),
                    "{name} at {x}, {y}"
                );
            }
            let tests: [(&str, Mask<8>, bool, bool); 8] = [
                ("is_finite", a.is_finite(), Lane::is_finite(x), x.is_finite()),
                ("is_nan", a.is_nan(), Lane::is_nan(x), x.is_nan()),
                (
                    "is_sign_negative",
                    a.is_sign_negative(),
                    Lane::is_sign_negative(x),
                    x.is_sign_negative(),
                ),
                ("lt", a.lt(b), Lane::lt(x, y), x < y),
                ("le", a.le(b), Lane::le(x, y), x <= y),
                ("gt", a.gt(b), Lane::gt(x, y), x > y),
                ("ge", a.ge(b), Lane::ge(x, y), x >= y),
                ("eq", a.eq(b), Lane::eq(x, y), x == y),
            ];
            for (name, lanes, lane, own) in tests {
                assert_eq!((F64x8::mask_lane(lanes, i), lane), (own, own), "{name} at {x}, {y}");
            }
        }
    }

    #[test]
    fn lanes_are_element_wise() {
        let a = F64x4::from_fn(|i| i as f64 - 1.5);
        let b = F64x4::splat(0.25);
        let c = a.mul_add(b, a) / b - a;
        for i in 0..4 {
            let x = a.lane(i);
            assert_eq!(c.lane(i).to_bits(), (x.mul_add(0.25, x) / 0.25 - x).to_bits());
        }
        let m = a.lt(F64x4::splat(0.0));
        assert_eq!(m, Mask([!0, !0, 0, 0]));
        assert!(F64x4::any(m) && !F64x4::all(m));
        assert_eq!(F64x4::bits(m), 0b0011);
        assert_eq!(F64x4::bits(!m), 0b1100);
        assert!(F64x4::all(m | !m) && !F64x4::any(m & !m));
        assert_eq!(<f64 as Lane>::bits(true), 1);
        assert_eq!(F64x4::select(m, -a, a), a.abs());
        assert_eq!(<F64x4 as Lane>::WIDTH, 4);
    }
}
