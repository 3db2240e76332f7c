//! The lane types of the CPU batch on x86-64: [`Ymm`], four `f64` lanes in one AVX2
//! register, and [`Zmm`], eight in one AVX-512 register, every [`Lane`] operation an
//! IEEE instruction over the whole register, or exact bit operations (the operations
//! that follow from these, `abs`, `min`, `max`, `gt`, `is_finite`, `any`, ..., are the
//! [`Lane`] trait's own), so each lane gets the bits `f64` gives (checked against `f64`'s
//! own operations by the tests below).
//!
//! Plain arrays of lanes give the same bits, but LLVM keeps many of an array's values
//! on the stack between operations; held as the register types they stay in registers,
//! and the ideal loop's start map takes about two thirds of the time (see
//! docs/benchmarks.md).
//!
//! A value of these types exists only where the CPU has its instructions: the types are
//! the batch crate's own, their values made only by a [`super::Group`] and the step it
//! runs, and [`super::Group::of`] refuses a kind the CPU lacks
//! ([`super::CpuLanes::is_available`]). That is what makes the `unsafe` calls of the
//! intrinsics below sound.

use core::arch::x86_64::*;
use core::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use pendubot_core::lane::Lane;

/// `2^52 + 1023`: adding it to an integer-valued `k` puts `k + 1023` (the biased
/// exponent) in the low bits.
const TWO_52_PLUS_BIAS: f64 = 4_503_599_627_370_496.0 + 1023.0;
/// `2^52`.
const TWO_52: f64 = 4_503_599_627_370_496.0;
/// The significand's bits of an `f64`.
const SIGNIFICAND: i64 = (1 << 52) - 1;

/// Four `f64` lanes in one AVX2 register.
#[derive(Debug, Clone, Copy)]
#[repr(transparent)]
pub struct Ymm(__m256d);

/// A mask of [`Ymm`]: each lane's 64 bits all ones (true) or zeros, as a compare gives.
#[derive(Debug, Clone, Copy)]
#[repr(transparent)]
pub struct YmmMask(__m256d);

/// Eight `f64` lanes in one AVX-512 register.
#[derive(Debug, Clone, Copy)]
#[repr(transparent)]
pub struct Zmm(__m512d);

/// A mask of [`Zmm`]: one bit per lane, as an AVX-512 compare gives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(transparent)]
pub struct ZmmMask(u8);

/// The operators `$trait` of a register type or mask `$t`, each through its intrinsic
/// `$f` (of two operands, or of one).
macro_rules! operators {
    ($t:ident: $($trait:ident $method:ident $f:ident $(, $o:ident)?);*) => {$(
        impl $trait for $t {
            type Output = $t;
            #[inline(always)]
            fn $method(self $(, $o: $t)?) -> $t {
                // SAFETY: the module's invariant (the CPU has the register's instructions).
                $t(unsafe { $f(self.0 $(, $o.0)?) })
            }
        }
    )*};
}

/// The lanes of a [`YmmMask`] flipped: all ones and all zeros swapped.
#[inline(always)]
unsafe fn ymm_not(m: __m256d) -> __m256d {
    // SAFETY: the module's invariant.
    unsafe { _mm256_xor_pd(m, _mm256_castsi256_pd(_mm256_set1_epi64x(-1))) }
}

operators!(YmmMask: BitAnd bitand _mm256_and_pd, o; BitOr bitor _mm256_or_pd, o; Not not ymm_not);
// Eight lanes, eight bits: every bit of the mask is a lane's.
operators!(ZmmMask: BitAnd bitand _kand_mask8, o; BitOr bitor _kor_mask8, o; Not not _knot_mask8);

/// [`Lane`] for a register type `$t` of `$n` lanes: written once, with the register's
/// intrinsics (of `f64` vectors, then of the same bits as 64-bit integers) named.
macro_rules! register_lanes {
    (
        $t:ident($v:ty; $n:literal), $mask:ident,
        [$set1:ident $add:ident $sub:ident $mul:ident $div:ident $fmadd:ident
            $sqrt:ident $xor:ident $and:ident $andnot:ident $or:ident $floor:ident $cmp:ident],
        [$cast:ident $uncast:ident $set1i:ident $andi:ident $ori:ident $shl:ident $shr:ident],
        select($sm:ident, $sa:ident, $sb:ident) $select:expr,
        bits($bm:ident) $bits:expr $(,)?
    ) => {
        operators!($t: Add add $add, o; Sub sub $sub, o; Mul mul $mul, o; Div div $div, o);

        // SAFETY (every `unsafe` below): the module's invariant, that the CPU has the
        // register's instructions; and an array of `$n` f64 is the register's bytes.
        impl Neg for $t {
            type Output = $t;
            #[inline(always)]
            fn neg(self) -> $t {
                // The sign bit flipped, as `-x` does.
                $t(unsafe { $xor(self.0, $set1(-0.0)) })
            }
        }

        impl Lane for $t {
            type Mask = $mask;
            const WIDTH: usize = $n;

            #[inline(always)]
            fn splat(v: f64) -> Self {
                $t(unsafe { $set1(v) })
            }
            #[inline(always)]
            fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
                $t(unsafe { core::mem::transmute::<[f64; $n], $v>(core::array::from_fn(f)) })
            }
            #[inline(always)]
            fn lane(self, i: usize) -> f64 {
                (unsafe { core::mem::transmute::<$v, [f64; $n]>(self.0) })[i]
            }
            #[inline(always)]
            fn set_lane(&mut self, i: usize, v: f64) {
                // A select in the register: a store of one lane and a load of the whole
                // register through memory would stall the load (10 % of the real plant's
                // profile, where a measured state is written lane by lane).
                let at = Self::from_fn(|j| j as f64).eq(Self::splat(i as f64));
                *self = Self::select(at, Self::splat(v), *self);
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                $t(unsafe { $fmadd(self.0, a.0, b.0) })
            }
            #[inline(always)]
            fn floor(self) -> Self {
                $t(unsafe { $floor::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(self.0) })
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                $t(unsafe { $sqrt(self.0) })
            }
            #[inline(always)]
            fn copysign(self, sign: Self) -> Self {
                let bit = Self::splat(-0.0).0;
                $t(unsafe { $or($andnot(bit, self.0), $and(bit, sign.0)) })
            }
            #[inline(always)]
            fn lt(self, o: Self) -> $mask {
                $mask(unsafe { $cmp::<_CMP_LT_OQ>(self.0, o.0) })
            }
            #[inline(always)]
            fn le(self, o: Self) -> $mask {
                $mask(unsafe { $cmp::<_CMP_LE_OQ>(self.0, o.0) })
            }
            #[inline(always)]
            fn eq(self, o: Self) -> $mask {
                $mask(unsafe { $cmp::<_CMP_EQ_OQ>(self.0, o.0) })
            }
            #[inline(always)]
            fn select(m: $mask, a: Self, b: Self) -> Self {
                let ($sm, $sa, $sb) = (m.0, a.0, b.0);
                $t(unsafe { $select })
            }
            #[inline(always)]
            fn bits(m: $mask) -> u64 {
                let $bm = m.0;
                $bits
            }
            #[inline(always)]
            fn exp2i(k: Self) -> Self {
                // k + 1023 lands in the low bits of 2^52 + k + 1023; shifted into the
                // exponent field.
                let v = (k + Self::splat(TWO_52_PLUS_BIAS)).0;
                $t(unsafe { $uncast($shl::<52>($cast(v))) })
            }
            #[inline(always)]
            fn split_exponent(self) -> (Self, Self) {
                unsafe {
                    let bits = $cast(self.0);
                    let one = $set1i(1.0f64.to_bits() as i64);
                    let m = $ori($andi(bits, $set1i(SIGNIFICAND)), one);
                    // The biased exponent as the low bits of 2^52 + field: exact.
                    let field = $andi($shr::<52>(bits), $set1i(0x7ff));
                    let e = $ori($set1i(TWO_52.to_bits() as i64), field);
                    ($t($uncast(m)), $t($uncast(e)) - Self::splat(TWO_52_PLUS_BIAS))
                }
            }
        }
    };
}

register_lanes! {
    Ymm(__m256d; 4), YmmMask,
    [_mm256_set1_pd _mm256_add_pd _mm256_sub_pd _mm256_mul_pd _mm256_div_pd _mm256_fmadd_pd
        _mm256_sqrt_pd _mm256_xor_pd _mm256_and_pd _mm256_andnot_pd
        _mm256_or_pd _mm256_round_pd _mm256_cmp_pd],
    [_mm256_castpd_si256 _mm256_castsi256_pd _mm256_set1_epi64x _mm256_and_si256 _mm256_or_si256
        _mm256_slli_epi64 _mm256_srli_epi64],
    // A mask's lanes are all ones or zeros, and `blendv` goes by each lane's top bit.
    select(m, a, b) _mm256_blendv_pd(b, a, m),
    bits(m) unsafe { _mm256_movemask_pd(m) } as u64,
}

register_lanes! {
    Zmm(__m512d; 8), ZmmMask,
    [_mm512_set1_pd _mm512_add_pd _mm512_sub_pd _mm512_mul_pd _mm512_div_pd _mm512_fmadd_pd
        _mm512_sqrt_pd _mm512_xor_pd _mm512_and_pd _mm512_andnot_pd
        _mm512_or_pd _mm512_roundscale_pd _mm512_cmp_pd_mask],
    [_mm512_castpd_si512 _mm512_castsi512_pd _mm512_set1_epi64 _mm512_and_si512 _mm512_or_si512
        _mm512_slli_epi64 _mm512_srli_epi64],
    select(m, a, b) _mm512_mask_blend_pd(m, b, a),
    bits(m) u64::from(m),
}

#[cfg(test)]
mod tests {
    use super::super::CpuLanes;
    use super::*;

    /// Arguments that reach every operation's edges: equal pairs (0 and -0 among them),
    /// either order, infinities, NaN, a subnormal, integers and halves for `floor` and
    /// `exp2i`.
    const XS: [f64; 16] = [
        -2.5,
        -0.0,
        0.0,
        0.5,
        1.5,
        2.5,
        f64::INFINITY,
        f64::NAN,
        -1.0,
        3.0,
        f64::NEG_INFINITY,
        1e-310,
        -7.25,
        1023.0,
        -1022.0,
        12345.678,
    ];
    const YS: [f64; 16] = [
        f64::NAN,
        f64::INFINITY,
        -0.0,
        0.5,
        0.5,
        -3.0,
        -0.0,
        -2.5,
        -1.0,
        f64::NAN,
        2.0,
        -1e-310,
        7.25,
        0.1,
        -0.0,
        f64::MIN_POSITIVE,
    ];

    /// An operation's name, its lanes' results, and `f64`'s of one lane's arguments.
    type Value<L> = (&'static str, L, fn(f64, f64, f64) -> f64);
    /// A test's name, its lanes' mask, and `f64`'s of one lane's arguments.
    type Test<M> = (&'static str, M, fn(f64, f64) -> bool);

    /// Every [`Lane`] operation of `L` gives in each lane the bits `f64`'s gives, on
    /// every pair of `XS` and `YS` in turn in every lane.
    fn every_operation_is_f64s_own<L: Lane>(name: &str) {
        let n = L::WIDTH;
        for shift in 0..XS.len() {
            let x = |i: usize| XS[(i + shift) % XS.len()];
            let y = |i: usize| YS[(i + shift) % YS.len()];
            let z = |i: usize| XS[(i + shift + 3) % XS.len()];
            let (a, b, c) = (L::from_fn(x), L::from_fn(y), L::from_fn(z));
            let (exp_m, exp_e) = a.abs().split_exponent();
            let values: [Value<L>; 15] = [
                ("add", a + b, |x, y, _| x + y),
                ("sub", a - b, |x, y, _| x - y),
                ("mul", a * b, |x, y, _| x * y),
                ("div", a / b, |x, y, _| x / y),
                ("neg", -a, |x, _, _| -x),
                ("mul_add", a.mul_add(b, c), |x, y, z| x.mul_add(y, z)),
                ("abs", a.abs(), |x, _, _| x.abs()),
                ("min", a.min(b), |x, y, _| x.min(y)),
                ("max", a.max(b), |x, y, _| x.max(y)),
                ("floor", a.floor(), |x, _, _| x.floor()),
                ("sqrt", a.sqrt(), |x, _, _| x.sqrt()),
                ("copysign", a.copysign(b), |x, y, _| x.copysign(y)),
                ("select", L::select(a.lt(b), a, c), |x, y, z| if x < y { x } else { z }),
                ("split_exponent m", exp_m, |x, _, _| Lane::split_exponent(x.abs()).0),
                ("split_exponent e", exp_e, |x, _, _| Lane::split_exponent(x.abs()).1),
            ];
            for (op, lanes, one) in values {
                for i in 0..n {
                    let (x, y) = (x(i), y(i));
                    let want = one(x, y, z(i));
                    let got = lanes.lane(i);
                    // Of 0 and -0, min and max may give either sign (see `Lane::min`).
                    let tie = matches!(op, "min" | "max") && x == 0.0 && y == 0.0;
                    let same = if want.is_nan() {
                        got.is_nan()
                    } else if tie {
                        got == want
                    } else {
                        got.to_bits() == want.to_bits()
                    };
                    // A split of what is not a positive normal number is unspecified.
                    let specified = !op.starts_with("split") || x.is_normal();
                    assert!(!specified || same, "{name} {op} at {x}, {y}: {got} against {want}");
                }
            }
            let tests: [Test<L::Mask>; 10] = [
                ("lt", a.lt(b), |x, y| x < y),
                ("le", a.le(b), |x, y| x <= y),
                ("gt", a.gt(b), |x, y| x > y),
                ("ge", a.ge(b), |x, y| x >= y),
                ("eq", a.eq(b), |x, y| x == y),
                ("is_finite", a.is_finite(), |x, _| x.is_finite()),
                ("is_nan", a.is_nan(), |x, _| x.is_nan()),
                ("is_sign_negative", a.is_sign_negative(), |x, _| x.is_sign_negative()),
                ("and", a.lt(b) & a.is_finite(), |x, y| x < y && x.is_finite()),
                ("or not", a.lt(b) | !b.is_nan(), |x, y| x < y || !y.is_nan()),
            ];
            for (op, mask, one) in tests {
                let want: Vec<bool> = (0..n).map(|i| one(x(i), y(i))).collect();
                let got: Vec<bool> = (0..n).map(|i| L::mask_lane(mask, i)).collect();
                assert_eq!(
                    got,
                    want,
                    "{name} {op} at {:?}, {:?}",
                    (0..n).map(x).collect::<Vec<_>>(),
                    (0..n).map(y).collect::<Vec<_>>()
                );
                let bits = want
                    .iter()
                    .enumerate()
                    .fold(0u64, |acc, (i, &w)| acc | u64::from(w) << i);
                assert_eq!(L::bits(mask), bits, "{name} {op}: bits");
                assert_eq!(L::any(mask), bits != 0, "{name} {op}: any");
                assert_eq!(L::all(mask), bits == (1 << n) - 1, "{name} {op}: all");
            }
        }
        // Every normal power of two.
        for k0 in (-1022..=1023).step_by(n) {
            let k = |i: usize| f64::from((k0 + i as i32).min(1023));
            let powers = L::exp2i(L::from_fn(k));
            for i in 0..n {
                assert_eq!(powers.lane(i), 2f64.powi(k(i) as i32), "{name} exp2i of {}", k(i));
            }
        }
        // Setting a lane leaves the others.
        for at in 0..n {
            let mut a = L::from_fn(|i| i as f64 + 0.5);
            a.set_lane(at, -2.0);
            let want: Vec<f64> = (0..n).map(|i| if i == at { -2.0 } else { i as f64 + 0.5 }).collect();
            assert_eq!(
                (0..n).map(|i| a.lane(i)).collect::<Vec<_>>(),
                want,
                "{name} set_lane {at}"
            );
        }
    }

    #[test]
    fn the_register_lanes_are_f64_in_every_lane() {
        // The one lane first: its operations are `f64`'s own, and the operations the
        // trait derives (`gt`, `any`, ...) agree with `f64`'s.
        every_operation_is_f64s_own::<f64>("f64");
        let mut checked = Vec::new();
        if CpuLanes::Avx2.is_available() {
            every_operation_is_f64s_own::<Ymm>("Ymm");
            checked.push("Ymm");
        }
        if CpuLanes::Avx512.is_available() {
            every_operation_is_f64s_own::<Zmm>("Zmm");
            checked.push("Zmm");
        }
        assert!(
            !checked.is_empty(),
            "this CPU has neither AVX2 with FMA nor AVX-512: no register lanes to check"
        );
    }
}
