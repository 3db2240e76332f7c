#![allow(missing_docs, reason = "placeholder until the portable lane type lands")]
//! Lanes: one `f64`, or several side by side, with the same IEEE operations lane by lane.

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// A lane type: plain `f64`, or `N` of them worked on element by element.
pub trait Lane:
    Copy + Send + Sync + 'static + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    /// A boolean per lane.
    type Mask: Copy + BitAnd<Output = Self::Mask> + BitOr<Output = Self::Mask> + Not<Output = Self::Mask>;
    /// Lanes.
    const WIDTH: usize;
    fn splat(v: f64) -> Self;
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self;
    fn lane(self, i: usize) -> f64;
    fn set_lane(&mut self, i: usize, v: f64);
    fn mul_add(self, a: Self, b: Self) -> Self;
    fn abs(self) -> Self;
    fn min(self, o: Self) -> Self;
    fn max(self, o: Self) -> Self;
    fn floor(self) -> Self;
    fn round_ties_even(self) -> Self;
    fn sqrt(self) -> Self;
    fn lt(self, o: Self) -> Self::Mask;
    fn le(self, o: Self) -> Self::Mask;
    fn gt(self, o: Self) -> Self::Mask;
    fn ge(self, o: Self) -> Self::Mask;
    fn eq(self, o: Self) -> Self::Mask;
    fn is_finite(self) -> Self::Mask;
    fn is_nan(self) -> Self::Mask;
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    fn any(m: Self::Mask) -> bool;
    fn all(m: Self::Mask) -> bool;
    fn mask_lane(m: Self::Mask, i: usize) -> bool;
}

impl Lane for f64 {
    type Mask = bool;
    const WIDTH: usize = 1;
    #[inline(always)]
    fn splat(v: f64) -> Self { v }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self { f(0) }
    #[inline(always)]
    fn lane(self, _i: usize) -> f64 { self }
    #[inline(always)]
    fn set_lane(&mut self, _i: usize, v: f64) { *self = v }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self { f64::mul_add(self, a, b) }
    #[inline(always)]
    fn abs(self) -> Self { f64::abs(self) }
    #[inline(always)]
    fn min(self, o: Self) -> Self { f64::min(self, o) }
    #[inline(always)]
    fn max(self, o: Self) -> Self { f64::max(self, o) }
    #[inline(always)]
    fn floor(self) -> Self { f64::floor(self) }
    #[inline(always)]
    fn round_ties_even(self) -> Self { f64::round_ties_even(self) }
    #[inline(always)]
    fn sqrt(self) -> Self { f64::sqrt(self) }
    #[inline(always)]
    fn lt(self, o: Self) -> bool { self < o }
    #[inline(always)]
    fn le(self, o: Self) -> bool { self <= o }
    #[inline(always)]
    fn gt(self, o: Self) -> bool { self > o }
    #[inline(always)]
    fn ge(self, o: Self) -> bool { self >= o }
    #[inline(always)]
    fn eq(self, o: Self) -> bool { self == o }
    #[inline(always)]
    fn is_finite(self) -> bool { f64::is_finite(self) }
    #[inline(always)]
    fn is_nan(self) -> bool { f64::is_nan(self) }
    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self { if m { a } else { b } }
    #[inline(always)]
    fn any(m: bool) -> bool { m }
    #[inline(always)]
    fn all(m: bool) -> bool { m }
    #[inline(always)]
    fn mask_lane(m: bool, _i: usize) -> bool { m }
}

/// `N` lanes of `f64`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct F64s<const N: usize>(pub [f64; N]);
/// A boolean per lane of [`F64s`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mask<const N: usize>(pub [bool; N]);
/// Four lanes (AVX2).
pub type F64x4 = F64s<4>;
/// Eight lanes (AVX-512).
pub type F64x8 = F64s<8>;

macro_rules! binary {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const N: usize> $tr for F64s<N> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self { Self(std::array::from_fn(|i| self.0[i] $op o.0[i])) }
        }
    };
}
binary!(Add, add, +);
binary!(Sub, sub, -);
binary!(Mul, mul, *);
binary!(Div, div, /);
impl<const N: usize> Neg for F64s<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self { Self(self.0.map(|x| -x)) }
}
impl<const N: usize> BitAnd for Mask<N> {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, o: Self) -> Self { Self(std::array::from_fn(|i| self.0[i] & o.0[i])) }
}
impl<const N: usize> BitOr for Mask<N> {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, o: Self) -> Self { Self(std::array::from_fn(|i| self.0[i] | o.0[i])) }
}
impl<const N: usize> Not for Mask<N> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self { Self(self.0.map(|b| !b)) }
}

impl<const N: usize> Lane for F64s<N> {
    type Mask = Mask<N>;
    const WIDTH: usize = N;
    #[inline(always)]
    fn splat(v: f64) -> Self { Self([v; N]) }
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self { Self(std::array::from_fn(f)) }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 { self.0[i] }
    #[inline(always)]
    fn set_lane(&mut self, i: usize, v: f64) { self.0[i] = v }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self { Self(std::array::from_fn(|i| self.0[i].mul_add(a.0[i], b.0[i]))) }
    #[inline(always)]
    fn abs(self) -> Self { Self(self.0.map(f64::abs)) }
    #[inline(always)]
    fn min(self, o: Self) -> Self { Self(std::array::from_fn(|i| self.0[i].min(o.0[i]))) }
    #[inline(always)]
    fn max(self, o: Self) -> Self { Self(std::array::from_fn(|i| self.0[i].max(o.0[i]))) }
    #[inline(always)]
    fn floor(self) -> Self { Self(self.0.map(f64::floor)) }
    #[inline(always)]
    fn round_ties_even(self) -> Self { Self(self.0.map(f64::round_ties_even)) }
    #[inline(always)]
    fn sqrt(self) -> Self { Self(self.0.map(f64::sqrt)) }
    #[inline(always)]
    fn lt(self, o: Self) -> Mask<N> { Mask(std::array::from_fn(|i| self.0[i] < o.0[i])) }
    #[inline(always)]
    fn le(self, o: Self) -> Mask<N> { Mask(std::array::from_fn(|i| self.0[i] <= o.0[i])) }
    #[inline(always)]
    fn gt(self, o: Self) -> Mask<N> { Mask(std::array::from_fn(|i| self.0[i] > o.0[i])) }
    #[inline(always)]
    fn ge(self, o: Self) -> Mask<N> { Mask(std::array::from_fn(|i| self.0[i] >= o.0[i])) }
    #[inline(always)]
    fn eq(self, o: Self) -> Mask<N> { Mask(std::array::from_fn(|i| self.0[i] == o.0[i])) }
    #[inline(always)]
    fn is_finite(self) -> Mask<N> { Mask(self.0.map(f64::is_finite)) }
    #[inline(always)]
    fn is_nan(self) -> Mask<N> { Mask(self.0.map(f64::is_nan)) }
    #[inline(always)]
    fn select(m: Mask<N>, a: Self, b: Self) -> Self { Self(std::array::from_fn(|i| if m.0[i] { a.0[i] } else { b.0[i] })) }
    #[inline(always)]
    fn any(m: Mask<N>) -> bool { m.0.iter().fold(false, |a, b| a | b) }
    #[inline(always)]
    fn all(m: Mask<N>) -> bool { m.0.iter().fold(true, |a, b| a & b) }
    #[inline(always)]
    fn mask_lane(m: Mask<N>, i: usize) -> bool { m.0[i] }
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
        }
    };
}
pub(crate) use per_lane;
