//! `N` lanes of `f64` as a plain array, every operation `f64`'s own in each lane: a lane
//! type that needs no particular CPU, for checking that code written over [`Lane`] gives
//! each lane the bits its `f64` version gives, on any machine (and, in functions compiled
//! for AVX2 or AVX-512, the instructions LLVM makes of the loops).

use core::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};
use pendubot_core::lane::Lane;

/// `N` lanes of `f64`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct F64s<const N: usize>(pub [f64; N]);

/// Four lanes, as one AVX2 register holds.
pub type F64x4 = F64s<4>;
/// Eight lanes, as one AVX-512 register holds.
pub type F64x8 = F64s<8>;

/// One boolean per lane of an [`F64s<N>`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mask<const N: usize>(pub [bool; N]);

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
        Mask(core::array::from_fn(|i| f(self.0[i], o.0[i])))
    }
}

macro_rules! operator {
    ($($trait:ident $method:ident $op:tt),*) => {$(
        impl<const N: usize> $trait for F64s<N> {
            type Output = Self;
            fn $method(self, o: Self) -> Self {
                self.zip(o, |a, b| a $op b)
            }
        }
    )*};
}
operator!(Add add +, Sub sub -, Mul mul *, Div div /);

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
    #[inline(always)]
    fn abs(self) -> Self {
        self.map(f64::abs)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        self.zip(o, f64::min)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        self.zip(o, f64::max)
    }
    #[inline(always)]
    fn floor(self) -> Self {
        self.map(f64::floor)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        self.zip(sign, f64::copysign)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> Mask<N> {
        self.test(o, |a, b| a < b)
    }
    #[inline(always)]
    fn le(self, o: Self) -> Mask<N> {
        self.test(o, |a, b| a <= b)
    }
    #[inline(always)]
    fn eq(self, o: Self) -> Mask<N> {
        self.test(o, |a, b| a == b)
    }
    #[inline(always)]
    fn is_sign_negative(self) -> Mask<N> {
        self.test(self, |a, _| a.is_sign_negative())
    }
    #[inline(always)]
    fn select(m: Mask<N>, a: Self, b: Self) -> Self {
        Self(core::array::from_fn(|i| if m.0[i] { a.0[i] } else { b.0[i] }))
    }
    #[inline(always)]
    fn bits(m: Mask<N>) -> u64 {
        (0..N).fold(0, |acc, i| acc | u64::from(m.0[i]) << i)
    }
    #[inline(always)]
    fn exp2i(k: Self) -> Self {
        k.map(<f64 as Lane>::exp2i)
    }
    #[inline(always)]
    fn split_exponent(self) -> (Self, Self) {
        let split = self.0.map(Lane::split_exponent);
        (Self(split.map(|s| s.0)), Self(split.map(|s| s.1)))
    }
}
